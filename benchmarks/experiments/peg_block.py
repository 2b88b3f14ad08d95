"""Writes the peg scene's fixture, placectl/scenes/data/peg/block.xml: a block with a blind, chamfered round hole.

MuJoCo collides the convex hull of a mesh, so a hole cannot be one geom. The hole is a regular polygon of
``N_SIDES`` boxes whose inscribed circle is the hole (radius ``HOLE_RADIUS_M``: 6.25 mm, 0.5 mm of
diametral clearance around the 12 mm peg), from the hole's bottom (the fixture frame F's origin, on the
12 mm base) up to ``CHAMFER_M`` under the block's top. There a ring of rim boxes stands back by the chamfer,
and a box tilted 45 degrees fills each corner between wall and rim, its inner face on the 45-degree slope:
the entry is a ``CHAMFER_M`` x 45 deg chamfer. Each box is a little wider than its side of the polygon so
the ring has no gaps; what sticks out lies behind the neighbours' faces (the hole is convex in each
layer), never in the hole. Four side boxes square the block off (40 x 40 mm).

    python benchmarks/experiments/peg_block.py [--chamfer-mm 0.5] [-o placectl/scenes/data/peg/block.xml]
"""

from __future__ import annotations

import argparse
import math

N_SIDES = 16
HOLE_RADIUS_M = 6.25e-3
HOLE_DEPTH_M = 20e-3
CHAMFER_M = 0.5e-3
WALL_M = 6e-3  # radial thickness of the wall and rim boxes
BLOCK_HALF_M = 20e-3
BASE_M = 12e-3  # the base under the hole's bottom (the stand's top is 12 mm under F)
OVERLAP = 1.05  # box width over the polygon's side


def _quat_z(angle_rad: float) -> tuple[float, float, float, float]:
    return (math.cos(angle_rad / 2), 0.0, 0.0, math.sin(angle_rad / 2))


def _quat_mul(p, q) -> tuple[float, float, float, float]:
    w1, x1, y1, z1 = p
    w2, x2, y2, z2 = q
    return (
        w1 * w2 - x1 * x2 - y1 * y2 - z1 * z2,
        w1 * x2 + x1 * w2 + y1 * z2 - z1 * y2,
        w1 * y2 - x1 * z2 + y1 * w2 + z1 * x2,
        w1 * z2 + x1 * y2 - y1 * x2 + z1 * w2,
    )


def _fmt(values) -> str:
    return " ".join(f"{v:.7g}" for v in values)


def _box(name: str, half_m, pos_m, quat=None) -> str:
    rot = f' quat="{_fmt(quat)}"' if quat is not None else ""
    return f'<geom name="{name}" size="{_fmt(half_m)}" pos="{_fmt(pos_m)}"{rot}/>'


def _half_side(radius_m: float) -> float:
    """Half the box width at a polygon of inscribed radius radius_m [m], a little over the polygon's side."""
    return OVERLAP * radius_m * math.tan(math.pi / N_SIDES)


def ring_geoms(chamfer_m: float) -> list[str]:
    """The hole's boxes, sector by sector: local x radial outwards, y tangential, z up (F)."""
    r, h, c = HOLE_RADIUS_M, HOLE_DEPTH_M, chamfer_m
    tilt = (math.cos(math.pi / 8), 0.0, math.sin(math.pi / 8), 0.0)  # 45 deg about y: x -> outwards and down
    geoms = []
    for k in range(N_SIDES):
        a = 2 * math.pi * k / N_SIDES
        ca, sa, qz = math.cos(a), math.sin(a), _quat_z(a)
        wall_r, rim_r = r + WALL_M / 2, r + c + WALL_M / 2
        geoms.append(
            _box(
                f"block_wall{k:02d}",
                (WALL_M / 2, _half_side(r + WALL_M), (h - c) / 2),
                (wall_r * ca, wall_r * sa, (h - c) / 2),
                qz,
            )
        )
        geoms.append(
            _box(
                f"block_rim{k:02d}",
                (WALL_M / 2, _half_side(r + c + WALL_M), c / 2),
                (rim_r * ca, rim_r * sa, h - c / 2),
                qz,
            )
        )
        # the slope from (r, h - c) to (r + c, h) in (radius, z); the box, c deep, lies behind it
        back = c / 2 / math.sqrt(2)
        box_r, box_z = r + c / 2 + back, h - c / 2 - back
        geoms.append(
            _box(
                f"block_chamfer{k:02d}",
                (c / 2, _half_side(r + c), c / math.sqrt(2)),
                (box_r * ca, box_r * sa, box_z),
                _quat_mul(qz, tilt),
            )
        )
    return geoms


def side_geoms() -> list[str]:
    inner = HOLE_RADIUS_M + WALL_M - 0.5e-3
    w = (BLOCK_HALF_M - inner) / 2
    z = HOLE_DEPTH_M / 2
    return [
        _box("block_side_east", (w, BLOCK_HALF_M, z), (inner + w, 0, z)),
        _box("block_side_west", (w, BLOCK_HALF_M, z), (-inner - w, 0, z)),
        _box("block_side_north", (inner, w, z), (0, inner + w, z)),
        _box("block_side_south", (inner, w, z), (0, -inner - w, z)),
    ]


def block_xml(chamfer_m: float = CHAMFER_M) -> str:
    geoms = [_box("block_base", (BLOCK_HALF_M, BLOCK_HALF_M, BASE_M / 2), (0, 0, -BASE_M / 2))]
    geoms += ring_geoms(chamfer_m) + side_geoms()
    body = "\n      ".join(geoms)
    d_mm, depth_mm, c_mm = 2e3 * HOLE_RADIUS_M, 1e3 * HOLE_DEPTH_M, 1e3 * chamfer_m
    return f"""<mujoco model="peg_block">
  <!-- The fixture of the peg-in-hole scene: a 40 x 40 x {1e3 * (BASE_M + HOLE_DEPTH_M):g} mm block with a
       blind hole {d_mm:g} mm across and {depth_mm:g} mm deep (0.5 mm of diametral clearance around the 12 mm peg),
       a {c_mm:g} mm x 45 deg chamfer at its entry. Frame F: z up, origin at the hole's bottom centre, on the
       {1e3 * BASE_M:g} mm base.
       MuJoCo collides convex shapes, so the hole is a {N_SIDES}-gon of boxes whose inscribed circle is the hole
       (block_wall*), under a ring of rim boxes (block_rim*) set back by the chamfer, with boxes tilted 45 deg
       between them (block_chamfer*). Written by benchmarks/experiments/peg_block.py. Lengths in metres. -->
  <default>
    <default class="block">
      <geom type="box" solref="0.004 1" solimp="0.95 0.99 0.001 0.5 2" friction="0.3 0.005 0.0001" condim="3"
            rgba="0.55 0.57 0.62 1"/>
    </default>
  </default>
  <worldbody>
    <body name="block" childclass="block">
      {body}
    </body>
  </worldbody>
</mujoco>
"""


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--chamfer-mm", type=float, default=CHAMFER_M * 1e3)
    parser.add_argument("-o", "--output", default="placectl/scenes/data/peg/block.xml")
    args = parser.parse_args()
    with open(args.output, "w") as f:
        f.write(block_xml(args.chamfer_mm * 1e-3))
    print(f"wrote {args.output}")


if __name__ == "__main__":
    main()
