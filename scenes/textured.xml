<?xml version="1.0" encoding="utf-8"?>
<!-- A textured floor under a mirror, written as Mitsuba 3's documentation writes its examples:
     a checkerboard reflectance on a rectangle, a gold mirror (a rectangle too) tilted down towards a
     point light near the floor. The mirror's caustic falls across the checks.
     Render: specpoly render scenes/textured.xml -o textured.exr -->
<scene version="3.0.0">
    <default name="spp" value="256"/>
    <default name="res" value="256"/>

    <integrator type="ptracer">
        <integer name="max_depth" value="3"/>
    </integrator>

    <sensor type="perspective">
        <float name="fov" value="50"/>
        <transform name="to_world">
            <lookat origin="0, -1.2, 2.4" target="0, 0.1, 0" up="0, 1, 0"/>
        </transform>
        <sampler type="independent">
            <integer name="sample_count" value="$spp"/>
        </sampler>
        <film type="hdrfilm">
            <integer name="width" value="$res"/>
            <integer name="height" value="$res"/>
            <rfilter type="box"/>
        </film>
    </sensor>

    <shape type="rectangle" id="floor">
        <transform name="to_world">
            <scale value="1.5"/>
        </transform>
        <bsdf type="diffuse">
            <texture type="checkerboard" name="reflectance">
                <rgb name="color0" value="0.8, 0.75, 0.7"/>
                <rgb name="color1" value="0.15, 0.2, 0.3"/>
                <transform name="to_uv">
                    <scale x="6" y="6"/>
                </transform>
            </texture>
        </bsdf>
    </shape>

    <shape type="rectangle" id="mirror">
        <transform name="to_world">
            <scale x="0.35" y="0.2"/>
            <rotate x="1" angle="120"/>
            <translate x="0.2" y="0.55" z="0.4"/>
        </transform>
        <bsdf type="conductor">
            <string name="material" value="Au"/>
        </bsdf>
    </shape>

    <emitter type="point">
        <point name="position" value="0.1, 0.1, 0.2"/>
        <rgb name="intensity" value="1.5"/>
    </emitter>
</scene>
