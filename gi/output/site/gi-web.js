// gi's bake in a browser: a second face on the files gi-view shows (docs/consume.md).
//
// Static meshes: three.js lightMap on uv1 from the MSFT_lightmap texture of baked.glb, RGBM
// (E = rgb * a * range, W/m^2); radiance = albedo * E / pi + emission (MeshLambertMaterial: gi
// bakes diffuse surfaces). Dynamic meshes: E(n) from the SH probes, interpolated at each object's
// centre as gi.probes.grid.ProbeSet.irradiance_coeffs_at does (never the sum of all probes).
// Display: exposure, Reinhard x / (1 + x), sRGB: what gi-view and preview.png do.
// Modes as gi-view's keys 1-4: full GI, direct only, lightmap only (E / pi, white), SH only;
// and key 5, flat: full GI from the flat lightmap where the bake is directional. A directional
// bake (--directional sh|monosh) lights each pixel for its normal-mapped normal n: eq. 8 in
// l <= 1 from the texel's L1 SH, E = 0.886227 L00 + 1.023327 (L1m1 n.y + L10 n.z + L11 n.x),
// the coefficients from the signed-RGBM textures that extras.gi.directional names
// (docs/consume.md), decoded texel by texel before filtering, as the RGBM lightmap.
//
// URL parameters: ?mode=full|direct|lightmap|sh|flat, &w=W&h=H (a fixed canvas, for tests),
// &ui=0.

import * as THREE from "three";
import { GLTFLoader } from "three/addons/loaders/GLTFLoader.js";
import { OrbitControls } from "three/addons/controls/OrbitControls.js";

export const MODES = ["full", "direct", "lightmap", "sh", "flat"];

function patchChunk(name, from, to) {
  const text = THREE.ShaderChunk[name];
  if (!text.includes(from)) throw new Error(`three.js ${THREE.REVISION}: ${name} has changed`);
  THREE.ShaderChunk[name] = text.replace(from, to);
}

// RGBM lightmaps (E = rgb * a * range; lightMapIntensity carries the range), decoded texel by
// texel and then filtered bilinearly: filtering rgb and a apart, as the hardware would, is off by
// several per cent where neighbouring texels differ (gi-view filters the float EXR the same way)
patchChunk("lightmap_pars_fragment", "uniform float lightMapIntensity;",
  `uniform float lightMapIntensity;
  // texel at of an RGBM texture (rgb * a), or of a signed one ((2 rgb - 1) * a)
  vec3 giTexel( sampler2D t, ivec2 at, ivec2 hi, bool isSigned ) {
    vec4 q = texelFetch( t, clamp( at, ivec2( 0 ), hi ), 0 );
    return ( isSigned ? 2.0 * q.rgb - 1.0 : q.rgb ) * q.a;
  }
  // the bilinear lookup of the decoded texels
  vec3 giBilinear( sampler2D t, vec2 uv, bool isSigned ) {
    ivec2 hi = textureSize( t, 0 ) - 1;
    vec2 p = uv * vec2( hi + 1 ) - 0.5;
    ivec2 i = ivec2( floor( p ) );
    vec2 f = p - floor( p );
    return mix( mix( giTexel( t, i, hi, isSigned ),
                     giTexel( t, i + ivec2( 1, 0 ), hi, isSigned ), f.x ),
                mix( giTexel( t, i + ivec2( 0, 1 ), hi, isSigned ),
                     giTexel( t, i + ivec2( 1, 1 ), hi, isSigned ), f.x ), f.y );
  }
  vec3 giLightmapE( vec2 uv ) { return giBilinear( lightMap, uv, false ); }`);
// a directional lightmap's L1 SH (GI_DIRECTIONAL: the material has them), signed RGBM:
// c = (2 rgb - 1) * a * range, decoded texel by texel and then filtered
patchChunk("lightmap_pars_fragment",
  "vec3 giLightmapE( vec2 uv ) { return giBilinear( lightMap, uv, false ); }",
  `vec3 giLightmapE( vec2 uv ) { return giBilinear( lightMap, uv, false ); }
  #ifdef GI_DIRECTIONAL
  uniform sampler2D giL00, giL1m1, giL10, giL11; // monosh: giL1m1 holds luminance's L1 (y, z, x)
  uniform vec4 giRange;
  uniform bool giUseSH, giMono;
  vec3 giDirectionalE( vec2 uv, vec3 n ) { // n: unit, world space
    vec3 l00 = giBilinear( giL00, uv, true ) * giRange.x;
    vec3 l1m1, l10, l11;
    if ( giMono ) {
      vec3 l1 = giBilinear( giL1m1, uv, true ) * giRange.y;
      float lum = dot( l00, vec3( 0.2126, 0.7152, 0.0722 ) );
      vec3 share = lum > 0.0 ? l00 / lum : vec3( 0.0 );
      l1m1 = l1.x * share; l10 = l1.y * share; l11 = l1.z * share;
    } else {
      l1m1 = giBilinear( giL1m1, uv, true ) * giRange.y;
      l10 = giBilinear( giL10, uv, true ) * giRange.z;
      l11 = giBilinear( giL11, uv, true ) * giRange.w;
    }
    return max( 0.886227 * l00 + 1.023327 * ( l1m1 * n.y + l10 * n.z + l11 * n.x ), 0.0 );
  }
  #endif`);
patchChunk("lights_fragment_maps",
  "vec3 lightMapIrradiance = lightMapTexel.rgb * lightMapIntensity;",
  `vec3 lightMapIrradiance = giLightmapE( vLightMapUv ) * lightMapIntensity;
  #ifdef GI_DIRECTIONAL
  if ( giUseSH )
    lightMapIrradiance = giDirectionalE( vLightMapUv,
                                         inverseTransformDirection( normal, viewMatrix ) );
  #endif`);
// exposure, then Reinhard (renderer.toneMapping = CustomToneMapping)
patchChunk("tonemapping_pars_fragment",
  "vec3 CustomToneMapping( vec3 color ) { return color; }",
  "vec3 CustomToneMapping( vec3 color ) { color *= toneMappingExposure; " +
  "return color / ( vec3( 1.0 ) + color ); }");

/** GLTFLoader plugin: MSFT_lightmap's texture as the material's lightMap (on its texCoord). */
class MSFTLightmap {
  constructor(parser) {
    this.parser = parser;
    this.name = "MSFT_lightmap";
  }

  extendMaterialParams(materialIndex, params) {
    const def = this.parser.json.materials[materialIndex];
    const ext = def.extensions && def.extensions[this.name];
    if (!ext) return Promise.resolve();
    params.lightMapIntensity = ext.extras.range;
    params.userData = { ...params.userData, giPage: ext.extras.page ?? 0 }; // the atlas page
    const lightmap = this.parser.assignTexture(params, "lightMap", ext.lightmapTexture);
    const block = def.extras?.gi?.directional;
    if (!block) return lightmap;
    const names = block.mode === "monosh" ? ["L00", "L1"] : ["L00", "L1m1", "L10", "L11"];
    const textures = names.map((name) =>
      this.parser.getDependency("texture", block.coefficients[name].index).then((t) => {
        t.colorSpace = THREE.NoColorSpace;
        return t;
      }));
    return Promise.all([lightmap, ...textures]).then(([, ...loaded]) => {
      params.userData.giDirectional = {
        mono: block.mode === "monosh", textures: loaded,
        range: names.map((name) => block.coefficients[name].range),
      };
    });
  }
}

/** L_lm (9 x 3, three.js order) at a point: trilinear over the probe grid's 8 corners,
 * renormalised over those not inside geometry; the nearest valid probe when none is. */
export function probeSH(probes, point) {
  const items = probes.probes;
  const valid = items.map((p) => !p.inside);
  const anyValid = valid.some((v) => v);
  const nearest = (count) => { // the nearest valid probe (any probe when none is valid)
    let best = -1, bestD = Infinity;
    for (let i = 0; i < count; i++) {
      if (!valid[i] && anyValid) continue;
      const q = items[i].position;
      const d = (q[0] - point[0]) ** 2 + (q[1] - point[1]) ** 2 + (q[2] - point[2]) ** 2;
      if (d < bestD) { bestD = d; best = i; }
    }
    return items[Math.max(best, 0)].coefficients;
  };
  const g = probes.grid;
  if (!g) return nearest(items.length);
  const u = [0, 1, 2].map((a) =>
    Math.min(Math.max((point[a] - g.origin[a]) / g.step[a], 0), g.shape[a] - 1));
  const i0 = u.map((v, a) => Math.max(Math.min(Math.floor(v), g.shape[a] - 2), 0));
  const f = u.map((v, a) => v - i0[a]);
  const total = Array.from({ length: 9 }, () => [0, 0, 0]);
  let weight = 0;
  for (const dx of [0, 1]) for (const dy of [0, 1]) for (const dz of [0, 1]) {
    const i = Math.min(i0[0] + dx, g.shape[0] - 1);
    const j = Math.min(i0[1] + dy, g.shape[1] - 1);
    const k = Math.min(i0[2] + dz, g.shape[2] - 1);
    const w = (dx ? f[0] : 1 - f[0]) * (dy ? f[1] : 1 - f[1]) * (dz ? f[2] : 1 - f[2]);
    const idx = (k * g.shape[1] + j) * g.shape[0] + i;
    if (valid[idx] && w > 0) {
      items[idx].coefficients.slice(0, 9).forEach((c, n) => {
        for (let ch = 0; ch < 3; ch++) total[n][ch] += w * c[ch];
      });
      weight += w;
    }
  }
  if (weight > 0) return total.map((c) => c.map((v) => v / weight));
  const gridCount = g.shape[0] * g.shape[1] * g.shape[2];
  return valid.slice(0, gridCount).some((v) => v) ? nearest(gridCount) : items[0].coefficients;
}

/** A gi material for one mesh: the glTF's colour, texture, emission and lightmap as a Lambert
 * surface, plus E(n) from SH coefficients of its own (uniforms giSH, giSHWeight). */
function giMaterial(source) {
  const m = new THREE.MeshLambertMaterial({
    color: source.color, map: source.map, emissive: source.emissive,
    emissiveIntensity: source.emissiveIntensity, emissiveMap: source.emissiveMap,
    lightMap: source.lightMap, lightMapIntensity: source.lightMapIntensity,
    side: source.side, name: source.name, vertexColors: source.vertexColors,
    normalMap: source.normalMap, normalScale: source.normalScale,
    normalMapType: source.normalMapType,
  });
  m.userData.giSH = { value: Array.from({ length: 9 }, () => new THREE.Vector3()) };
  m.userData.giSHWeight = { value: 0 };
  m.userData.given = { color: m.color.clone(), map: m.map, emissive: m.emissive.clone(),
                       lightMap: m.lightMap, lightMapIntensity: m.lightMapIntensity,
                       page: source.userData?.giPage ?? 0 };
  const d = source.userData?.giDirectional;
  m.userData.giUseSH = { value: !!d };
  if (d) {
    m.defines = { ...m.defines, GI_DIRECTIONAL: "" };
    m.userData.directional = true;
  }
  m.onBeforeCompile = (shader) => {
    shader.uniforms.giSH = m.userData.giSH;
    shader.uniforms.giSHWeight = m.userData.giSHWeight;
    if (d) {
      const [l00, l1a, l1b, l1c] = d.textures;
      Object.assign(shader.uniforms, {
        giL00: { value: l00 }, giL1m1: { value: l1a }, giL10: { value: l1b ?? l1a },
        giL11: { value: l1c ?? l1a }, giMono: { value: d.mono }, giUseSH: m.userData.giUseSH,
        giRange: { value: new THREE.Vector4(d.range[0], d.range[1], d.range[2] ?? 0,
                                            d.range[3] ?? 0) },
      });
    }
    shader.fragmentShader = shader.fragmentShader
      .replace("#include <lights_pars_begin>",
        "#include <lights_pars_begin>\nuniform vec3 giSH[ 9 ];\nuniform float giSHWeight;")
      .replace("#include <lights_fragment_maps>",
        "#include <lights_fragment_maps>\n" +
        "irradiance += giSHWeight * shGetIrradianceAt( " +
        "transformNormalByInverseViewMatrix( geometryNormal, viewMatrix ), giSH );");
  };
  return m;
}

function loadTexture(url, range) {
  return new THREE.TextureLoader().loadAsync(url).then((t) => {
    t.flipY = false; // glTF's UV convention, as the lightmap in baked.glb
    t.channel = 1;
    t.colorSpace = THREE.NoColorSpace;
    t.generateMipmaps = false;
    t.minFilter = t.magFilter = THREE.LinearFilter;
    t.wrapS = t.wrapT = THREE.ClampToEdgeWrapping;
    t.userData.range = range;
    return t;
  });
}

async function main() {
  const params = new URLSearchParams(location.search);
  const site = await (await fetch("./gi-site.json")).json();
  const fixed = params.has("w") && params.has("h");
  const size = () => fixed ? [Number(params.get("w")), Number(params.get("h"))]
    : [innerWidth, innerHeight];
  const renderer = new THREE.WebGLRenderer({ antialias: !fixed, preserveDrawingBuffer: true });
  renderer.setPixelRatio(fixed ? 1 : devicePixelRatio);
  renderer.setSize(...size());
  renderer.toneMapping = THREE.CustomToneMapping;
  renderer.outputColorSpace = THREE.SRGBColorSpace;
  document.body.prepend(renderer.domElement);

  const loader = new GLTFLoader().register((parser) => new MSFTLightmap(parser));
  const gltf = await loader.loadAsync(`./${site.glb}`);
  const probesUrl = gltf.parser.json.extras?.gi?.probes;
  const probes = probesUrl ? await (await fetch(`./${probesUrl}`)).json() : null;
  const direct = await Promise.all(site.direct.map((p) => loadTexture(`./${p.png}`, p.range)));

  const scene = gltf.scene;
  const lights = [];
  scene.traverse((o) => { if (o.isLight) lights.push(o); });
  lights.forEach((l) => l.removeFromParent()); // the lightmap holds their light already
  const meshes = [];
  scene.updateMatrixWorld(true);
  scene.traverse((o) => {
    if (!o.isMesh) return;
    o.material = giMaterial(o.material);
    let node = o, dynamic = false;
    for (; node; node = node.parent) dynamic ||= node.userData?.gi?.dynamic === true;
    const centre = new THREE.Box3().setFromObject(o).getCenter(new THREE.Vector3());
    meshes.push({ mesh: o, dynamic, centre });
  });
  const staticBox = new THREE.Box3();
  meshes.filter((m) => !m.dynamic).forEach((m) => staticBox.expandByObject(m.mesh));
  const staticCentre = staticBox.getCenter(new THREE.Vector3());
  for (const m of meshes) { // SH at the object's centre; static ones at the scene's, as gi-view
    const at = m.dynamic ? m.centre : staticCentre;
    m.sh = probes ? probeSH(probes, at.toArray()) : null;
    if (m.sh) m.mesh.material.userData.giSH.value.forEach((v, n) => v.fromArray(m.sh[n]));
  }

  const cam = site.camera;
  const distance = new THREE.Vector3(...cam.eye).distanceTo(new THREE.Vector3(...cam.target));
  const camera = new THREE.PerspectiveCamera(cam.fov, size()[0] / size()[1], 0.01 * distance,
                                             1000 * distance);
  camera.position.set(...cam.eye);
  camera.lookAt(...cam.target);
  const controls = new OrbitControls(camera, renderer.domElement);
  controls.target.set(...cam.target);
  controls.update();
  scene.background = new THREE.Color(0, 0, 0);

  let mode = "full", stops = 0;
  const render = () => {
    renderer.toneMappingExposure = site.exposure * 2 ** stops;
    renderer.render(scene, camera);
  };
  const setMode = (name) => {
    if (!MODES.includes(name)) throw new Error(`no mode ${name}`);
    if (name === "sh" && !probes) throw new Error("no probes in this bake");
    mode = name;
    for (const { mesh, dynamic } of meshes) {
      const mat = mesh.material, given = mat.userData.given;
      const useSH = dynamic || mode === "sh";
      const white = !dynamic && mode === "lightmap";
      const directPage = direct[given.page];
      mat.lightMap = useSH ? null : mode === "direct" ? directPage : given.lightMap;
      mat.lightMapIntensity = mode === "direct" ? directPage.userData.range
        : given.lightMapIntensity;
      mat.color.copy(white ? new THREE.Color(1, 1, 1) : given.color);
      mat.map = white ? null : given.map;
      mat.emissive.copy(white ? new THREE.Color(0, 0, 0) : given.emissive);
      mat.userData.giSHWeight.value = useSH && probes ? 1 : 0;
      mat.userData.giUseSH.value = !!mat.userData.directional && mode !== "flat" &&
        mode !== "direct";
      mat.needsUpdate = true;
    }
    document.querySelectorAll("#modes button").forEach((b) =>
      b.classList.toggle("on", b.textContent === name));
    render();
  };
  const setExposure = (s) => {
    stops = s;
    document.getElementById("stops").textContent = s === 0 ? "±0" : (s > 0 ? "+" : "") + s;
    render();
  };

  const panel = document.getElementById("panel");
  if (params.get("ui") === "0") panel.classList.add("hidden");
  for (const name of MODES) {
    const b = document.createElement("button");
    b.textContent = name;
    b.disabled = name === "sh" && !probes;
    b.onclick = () => setMode(name);
    document.getElementById("modes").append(b);
  }
  document.getElementById("exposure").oninput = (e) => setExposure(Number(e.target.value));
  addEventListener("keydown", (e) => {
    const n = "12345".indexOf(e.key);
    if (n >= 0 && !(MODES[n] === "sh" && !probes)) setMode(MODES[n]);
  });
  controls.addEventListener("change", render);
  addEventListener("resize", () => {
    if (fixed) return;
    renderer.setSize(...size());
    camera.aspect = size()[0] / size()[1];
    camera.updateProjectionMatrix();
    render();
  });
  setMode(params.get("mode") || "full");
  document.getElementById("status").textContent =
    `${site.scene}: ${meshes.length} meshes (${meshes.filter((m) => m.dynamic).length} ` +
    `dynamic), ${probes ? probes.probes.length : 0} probes — keys 1–5 for the modes`;
  const setVisible = (name, visible) => {
    meshes.filter((m) => m.mesh.name === name || m.mesh.parent?.name === name)
      .forEach((m) => { m.mesh.visible = visible; });
    render();
  };
  return { setMode, setExposure, setVisible, render, probeSH: (p) => probeSH(probes, p),
           probeSHOf: probeSH,
           directional: meshes.some((m) => m.mesh.material.userData.directional),
           meshes: meshes.map((m) => ({ name: m.mesh.name, dynamic: m.dynamic,
                                        centre: m.centre.toArray(), sh: m.sh })),
           three: THREE.REVISION };
}

// window.gi.ready resolves when the first frame is drawn (the tests wait on it)
window.gi = { ready: main() };
window.gi.ready.then((api) => Object.assign(window.gi, api), (err) => {
  document.getElementById("status").textContent = `error: ${err.message}`;
  console.error(err);
});
