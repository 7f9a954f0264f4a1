#version 330 core
// Coverage, at even antialias factors and at 1: for each 2x2 block of samples that one
// invocation of the shading pass shades (shade.frag.glsl, PS_AA 2), the depth 0 where one
// of them is on the mesh (the surface plane: surface.glsl, inserted by core/render.c) and
// 1 where none is. The shading pass tests its depth against it, so that llvmpipe skips
// the blocks of background before the shader.

void main()
{
    ivec2 base = ivec2(gl_FragCoord.xy) * 2;
    bool on = surface_on(surface_at(base)) ||
              surface_on(surface_at(base + ivec2(1, 0))) ||
              surface_on(surface_at(base + ivec2(0, 1))) ||
              surface_on(surface_at(base + ivec2(1, 1)));
    gl_FragDepth = on ? 0.0 : 1.0;
}
