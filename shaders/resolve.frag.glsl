#version 330 core
// Resolve: the box filter over each output pixel's antialias x antialias samples (on
// premultiplied colour), un-premultiplied for 8-bit straight-alpha output, and flipped
// vertically so that the readback's first row is the image's top row.
uniform sampler2D u_color;   // premultiplied, antialias x the output size
uniform int u_aa;
uniform int u_height;        // output height in pixels

out vec4 o_color;

void main()
{
    ivec2 p = ivec2(gl_FragCoord.xy);
    ivec2 base = ivec2(p.x, u_height - 1 - p.y) * u_aa;
    vec4 sum = vec4(0.0);
    for (int j = 0; j < u_aa; j++)
        for (int i = 0; i < u_aa; i++) sum += texelFetch(u_color, base + ivec2(i, j), 0);
    sum /= float(u_aa * u_aa);
    o_color = sum.a > 0.0 ? vec4(clamp(sum.rgb / sum.a, 0.0, 1.0), sum.a) : vec4(0.0);
}
