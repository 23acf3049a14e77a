#version 330 core
uniform mat4 u_view;           // V: world → camera, m; rigid (camera looks down −z)
uniform mat4 u_proj;           // proj: camera → clip, GL perspective widened for the guard band
uniform mat3 u_normal_matrix;  // inverse-transpose of V's 3×3: world → camera normals, invertible

in vec3 in_position;  // world space, m
in vec3 in_normal;    // world space, unit
in vec2 in_uv;        // glTF TEXCOORD_0 (v down); only read for alpha-masked meshes

out vec3 v_position_vs;
out vec3 v_normal_vs;
out vec2 v_uv;

void main() {
    vec4 p = u_view * vec4(in_position, 1.0);
    v_position_vs = p.xyz;
    v_normal_vs = u_normal_matrix * in_normal;
    v_uv = in_uv;
    gl_Position = u_proj * p;
}
