// What a ray that leaves the scene sees (gi.scene.model.Environment): nothing, a constant, the
// gradient sky of gi.envmap.load.sky (horizon to zenith above, ground below) or a map, resampled by
// the host to an equirect W x H (row 0 = +Y, as three.js reads it) and looked up nearest.

typedef struct {
    int kind; // 0 none, 1 constant, 2 gradient, 3 map
    int width, height;
    float intensity;
    float flat[3], zenith[3], horizon[3], ground[3];
} EnvParams;

inline float3 v3(const float *p)
{
    return (float3)(p[0], p[1], p[2]);
}

// The host packs EnvParams as 16 floats (gi/envmap/environment.py, environment_params).
inline EnvParams env_unpack(__global const float *p)
{
    EnvParams e;
    e.kind = (int)p[0];
    e.width = (int)p[1];
    e.height = (int)p[2];
    e.intensity = p[3];
    for (int c = 0; c < 3; ++c) {
        e.flat[c] = p[4 + c];
        e.zenith[c] = p[7 + c];
        e.horizon[c] = p[10 + c];
        e.ground[c] = p[13 + c];
    }
    return e;
}

inline float3 environment_radiance(const EnvParams *env, __global const float *map, float3 d)
{
    if (env->kind == 1)
        return v3(env->flat) * env->intensity;
    if (env->kind == 2) {
        if (d.y <= 0.0f)
            return v3(env->ground);
        const float up = fmin(d.y, 1.0f);
        return v3(env->horizon) * (1.0f - up) + v3(env->zenith) * up;
    }
    if (env->kind == 3) {
        const float u = atan2(d.z, d.x) / (2.0f * M_PI_F) + 0.5f;
        const float v = 0.5f - asin(clamp(d.y, -1.0f, 1.0f)) / M_PI_F;
        const int i = clamp((int)(u * env->width), 0, env->width - 1);
        const int j = clamp((int)(v * env->height), 0, env->height - 1);
        return vload3(j * env->width + i, map) * env->intensity;
    }
    return (float3)(0.0f);
}
