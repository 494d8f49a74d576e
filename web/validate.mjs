// Validate glTF files with the Khronos glTF Validator: prints one JSON report per file.
// usage: node web/validate.mjs FILE.glb [...]
import { readFile } from "node:fs/promises";
import validator from "gltf-validator";

for (const path of process.argv.slice(2)) {
  const report = await validator.validateBytes(new Uint8Array(await readFile(path)), {
    maxIssues: 200,
  });
  console.log(JSON.stringify({ path, issues: report.issues }));
}
