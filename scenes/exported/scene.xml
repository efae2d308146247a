<?xml version="1.0" encoding="utf-8"?>
<!-- A scene as an exporter writes one: OBJ meshes in a folder beside it (z up), a camera whose
     to_world matrix holds a reflection (the image is mirrored, as Mitsuba renders it), twosided
     diffuse on the floor, a smooth concave mirror and a point light before it.
     Render: specpoly render scenes/exported/scene.xml -o exported.exr -->
<scene version="3.0.0">
    <default name="spp" value="64"/>
    <default name="resx" value="320"/>
    <default name="resy" value="240"/>
    <integrator type="path">
        <integer name="max_depth" value="3"/>
    </integrator>
    <sensor type="perspective" id="Camera">
        <string name="fov_axis" value="x"/>
        <float name="fov" value="39.597755"/>
        <float name="near_clip" value="0.100000"/>
        <float name="far_clip" value="100.000000"/>
        <transform name="to_world">
            <matrix value="0.99768376 -0.05009096 -0.04602332 0.30000001 0.06802390 0.73466748 0.67500859 -2.20000005 0.00000000 0.67657578 -0.73637307 2.40000010 0.00000000 0.00000000 0.00000000 1.00000000"/>
        </transform>
        <sampler type="independent">
            <integer name="sample_count" value="$spp"/>
        </sampler>
        <film type="hdrfilm">
            <integer name="width" value="$resx"/>
            <integer name="height" value="$resy"/>
            <rfilter type="box"/>
        </film>
    </sensor>
    <bsdf type="twosided" id="mat-Floor">
        <bsdf type="diffuse">
            <rgb name="reflectance" value="0.800000 0.750000 0.700000"/>
        </bsdf>
    </bsdf>
    <bsdf type="conductor" id="mat-Mirror">
        <string name="material" value="Ag"/>
    </bsdf>
    <emitter type="point" id="Light">
        <point name="position" x="0.250000" y="0.000000" z="0.500000"/>
        <rgb name="intensity" value="2.000000"/>
    </emitter>
    <shape type="obj" id="Floor">
        <string name="filename" value="meshes/Floor.obj"/>
        <ref id="mat-Floor" name="bsdf"/>
    </shape>
    <shape type="obj" id="Mirror">
        <string name="filename" value="meshes/Mirror.obj"/>
        <ref id="mat-Mirror" name="bsdf"/>
    </shape>
</scene>
