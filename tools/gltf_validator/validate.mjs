// Validate glTF/GLB files with the Khronos glTF-Validator and print one JSON array of reports.
// Usage: node validate.mjs FILE [FILE ...]
// Each entry: {"file": ..., "report": <validator report>} or {"file": ..., "error": <message>}.
// Exit code 0 when every file was validated (whatever the report says), 1 on a usage or load error.
import { readFile } from "node:fs/promises";
import path from "node:path";
import validator from "gltf-validator";

const files = process.argv.slice(2);
if (files.length === 0) {
  console.error("usage: node validate.mjs FILE [FILE ...]");
  process.exit(1);
}
const out = [];
let failed = false;
for (const file of files) {
  try {
    const bytes = new Uint8Array(await readFile(file));
    const report = await validator.validateBytes(bytes, {
      uri: path.basename(file),
      maxIssues: 0, // 0 = report every issue
      externalResourceFunction: (uri) =>
        readFile(path.resolve(path.dirname(file), decodeURIComponent(uri))).then((b) => new Uint8Array(b)),
    });
    out.push({ file, report });
  } catch (e) {
    failed = true;
    out.push({ file, error: String(e) });
  }
}
console.log(JSON.stringify(out));
process.exit(failed ? 1 : 0);
