"""GLSL shared by the viewer's programs: SH irradiance from the packed A_lm texture (paper
§5.2.4, eq. 8) and the display chain (exposure, Reinhard, sRGB). No lighting is computed here:
E(n) = sum_k L_k A_k(n) is a texture read per coefficient group and a dot product."""

import numpy as np

SH_IRRADIANCE = """
uniform sampler2D alm;        // alm_rgba.exr: four coefficients per texel, groups stacked
uniform int alm_groups;
uniform int alm_m;
uniform int k_count;
uniform vec3 coeffs[81];      // L_lm (radiance), from sh.json or the probes

// paraboloid (s, t) = n.xy / (1 + |n.z|), clamped half a texel inside its side so bilinear
// filtering mixes neither the two sides nor two groups
vec2 alm_uv(vec3 n, int g) {
    float side = n.z >= 0.0 ? 0.0 : 1.0;
    vec2 st = n.xy / (1.0 + abs(n.z));
    float m = float(alm_m);
    float x = clamp((st.x + 1.0) * 0.5 * m, 0.5, m - 0.5);
    float y = clamp((1.0 - st.y) * 0.5 * m, 0.5, m - 0.5);
    return vec2((side * m + x) / (2.0 * m), (float(g) * m + y) / (float(alm_groups) * m));
}

vec3 sh_irradiance(vec3 n) {
    vec3 e = vec3(0.0);
    for (int g = 0; g < alm_groups; ++g) {
        vec4 a = texture(alm, alm_uv(n, g));
        for (int c = 0; c < 4; ++c) {
            int k = 4 * g + c;
            if (k < k_count) e += a[c] * coeffs[k];
        }
    }
    return e;
}
"""

DISPLAY = """
uniform float exposure;
vec3 srgb(vec3 x) {
    return mix(12.92 * x, 1.055 * pow(x, vec3(1.0 / 2.4)) - 0.055, step(0.0031308, x));
}
vec4 display(vec3 radiance) {
    vec3 x = max(radiance * exposure, 0.0);
    return vec4(srgb(x / (1.0 + x)), 1.0);
}
"""


def set_sh_uniforms(program, coeffs, m: int) -> None:

    c = np.zeros((81, 3), np.float32)
    c[: len(coeffs)] = coeffs
    program["coeffs"].write(c.tobytes())
    program["k_count"].value = len(coeffs)
    program["alm_groups"].value = -(-len(coeffs) // 4)
    program["alm_m"].value = m
