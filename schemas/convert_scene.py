"""SceneBundle (placectl/scenes/bundle.py) <-> SceneBundleModel (schemas/scene_bundle.py), and the description
of a bundle that crossed the wire, kept by digest (a worker decodes the same scene once per problem)."""

from __future__ import annotations

from collections import OrderedDict

from placectl.scenes.bundle import SceneBundle
from placectl.scenes.description import SceneDescription, default_scene, describe
from placectl.schemas.scene_bundle import SceneBundleModel, SceneFileEntry

MAX_DESCRIBED = 16
_described: OrderedDict[str, SceneDescription] = OrderedDict()


def bundle_to_model(bundle: SceneBundle) -> SceneBundleModel:
    return SceneBundleModel(
        source=bundle.source,
        format=bundle.format,
        document=bundle.document,
        files=[SceneFileEntry(name=n, data=d) for n, d in bundle.files],
    )


def bundle_from_model(model: SceneBundleModel) -> SceneBundle:
    return SceneBundle(model.source, model.format, model.document, tuple((f.name, f.data) for f in model.files))


def description_of(model: SceneBundleModel | None) -> SceneDescription:
    """The scene a wire bundle describes (None: the bundled cover); SceneError if its document does not validate."""
    if model is None:
        return default_scene()
    bundle = bundle_from_model(model)
    digest = bundle.digest
    if digest in _described:
        _described.move_to_end(digest)
        return _described[digest]
    desc = describe(bundle)
    _described[digest] = desc
    while len(_described) > MAX_DESCRIBED:
        _described.popitem(last=False)
    return desc


def scene_bundle_model(desc: SceneDescription) -> SceneBundleModel | None:
    """The wire form of a scene: None for the bundled cover (the default every service holds)."""
    return None if desc == default_scene() else bundle_to_model(desc.bundle)
