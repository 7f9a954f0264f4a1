#version 330 core
// The benchmark's floor: the mesh in one flat colour (premultiplied, opaque).
out vec4 o_color;
void main() { o_color = vec4(0.8, 0.8, 0.8, 1.0); }
