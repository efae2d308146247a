"""The plugins Mitsuba 3's documentation lists (3.5 to 3.9), by kind, and a minimal scene that
puts one of them where its kind goes, for the loader's plugin checks (tests/scene/test_plugins.py)
and the file fuzzing (fuzz_cases.py)."""

DOCUMENTED = {
    "bsdf": ("diffuse", "dielectric", "thindielectric", "roughdielectric", "conductor", "roughconductor", "hair",
             "measured", "pplastic", "plastic", "roughplastic", "bumpmap", "normalmap", "blendbsdf", "mask",
             "twosided", "polarizer", "retarder", "circular", "measured_polarized", "principled", "principledthin",
             "null"),
    "emitter": ("area", "point", "constant", "envmap", "spot", "projector", "directional", "directionalarea"),
    "shape": ("obj", "ply", "serialized", "sphere", "disk", "rectangle", "cube", "cylinder", "bsplinecurve",
              "linearcurve", "sdfgrid", "shapegroup", "instance", "ellipsoids", "ellipsoidsmesh"),
    "sensor": ("perspective", "thinlens", "orthographic", "radiancemeter", "irradiancemeter", "distant", "batch"),
    "texture": ("bitmap", "checkerboard", "mesh_attribute", "volume"),
    "integrator": ("direct", "path", "aov", "volpath", "volpathmis", "ptracer", "prb", "prb_basic",
                   "direct_projective", "prb_projective", "moment", "stokes", "depth"),
    "film": ("hdrfilm", "specfilm"),
    "rfilter": ("box", "tent", "gaussian", "mitchell", "catmullrom", "lanczos"),
    "sampler": ("independent", "stratified", "multijitter", "orthogonal", "ldsampler"),
    "medium": ("homogeneous", "heterogeneous"),
}

_SLOTS = {
    "bsdf": '<shape type="rectangle" id="thing"><bsdf type="{}"/></shape>',
    "emitter": '<emitter type="{}"/>',
    "shape": '<shape type="{}"/>',
    "texture": '<shape type="rectangle" id="thing"><bsdf type="diffuse"><texture type="{}" name="reflectance"/></bsdf>'
               '</shape>',
    "medium": '<shape type="rectangle" id="thing"><bsdf type="null"/><medium type="{}" name="interior"/></shape>',
}


def scene_with(kind: str, plugin: str) -> str:
    """A scene (a floor rectangle, a point light, a perspective camera) with `plugin` of `kind` in
    its place: the BSDF, texture or medium of a second rectangle, one more emitter or shape, or
    the scene's sensor, integrator, film, reconstruction filter or sampler."""
    integrator = plugin if kind == "integrator" else "ptracer"
    film = plugin if kind == "film" else "hdrfilm"
    rfilter = plugin if kind == "rfilter" else "box"
    sampler = plugin if kind == "sampler" else "independent"
    sensor = plugin if kind == "sensor" else "perspective"
    extra = _SLOTS[kind].format(plugin) if kind in _SLOTS else ""
    return f"""<scene version="3.0.0">
  <integrator type="{integrator}"/>
  <sensor type="{sensor}">
    <transform name="to_world"><lookat origin="0, 0, 2" target="0, 0, 0" up="0, 1, 0"/></transform>
    <sampler type="{sampler}"><integer name="sample_count" value="4"/></sampler>
    <film type="{film}"><integer name="width" value="4"/><integer name="height" value="4"/><rfilter type="{rfilter}"/>
    </film>
  </sensor>
  <shape type="rectangle" id="floor"><bsdf type="diffuse"/></shape>
  <emitter type="point"><point name="position" value="0, 0, 1"/></emitter>
  {extra}
</scene>
"""
