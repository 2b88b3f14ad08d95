"""How well a scene's touch-offs read where the fixture stands: their error in random worlds.

The bundled cover_located scene's probes (placectl/sim/locate.py) run in ``--worlds`` worlds drawn within
``--tolerance`` (x/y, z [mm], yaw [deg]; friction and the part's mass within +-30 %), and each reading is
compared with the world's true offset of the jig along that axis. Prints the mean and largest error per
axis [mm], the probes that met nothing, and the time per world.

    python benchmarks/experiments/touch_off.py --worlds 40 --tolerance 3,1,2
"""

from __future__ import annotations

import argparse
import os
import sys
import time

import numpy as np


def main(argv: list[str] | None = None) -> int:
    sys.path.insert(0, os.path.dirname(__file__))
    from robust import _tolerance

    from placectl.scenes.description import bundled_scene
    from placectl.schemas.options import Tolerances
    from placectl.search.robust import uncertainty_of
    from placectl.sim.rollout import Simulator
    from placectl.sim.scene import SceneConfig
    from placectl.sim.worlds import validation_worlds

    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--scene", default="cover_located")
    parser.add_argument("--worlds", type=int, default=40)
    parser.add_argument("--tolerance", default="3,1,2")
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args(argv)
    u = uncertainty_of(Tolerances(jig_tolerance=_tolerance(args.tolerance), friction_tolerance=0.3, mass_tolerance=0.3))
    sim = Simulator(SceneConfig(scene=bundled_scene(args.scene)))
    locator = sim.locator
    errors, missed = [], 0
    t0 = time.perf_counter()
    for world in validation_worlds(u, args.worlds, args.seed, 0):
        sim.worlds.apply(world)
        try:
            offsets = locator.offsets_m(world)
        finally:
            sim.worlds.restore()
        missed += sum(o is None for o in offsets)
        errors.append([np.nan if o is None else o - world[p.axis] for o, p in zip(offsets, locator.probes)])
    per_world_s = (time.perf_counter() - t0) / args.worlds
    e = np.abs(np.array(errors)) * 1000
    axes = ["xy"[p.axis] for p in locator.probes]
    print(f"{args.scene}: {args.worlds} worlds within {args.tolerance} (mm, mm, deg), friction and mass +-30 %")
    for i, axis in enumerate(axes):
        print(f"  {axis}: error mean {np.nanmean(e[:, i]):.2f} mm, largest {np.nanmax(e[:, i]):.2f} mm")
    print(f"  probes that met nothing: {missed}; {per_world_s * 1000:.0f} ms per world for all probes")
    return 0


if __name__ == "__main__":
    sys.exit(main())
