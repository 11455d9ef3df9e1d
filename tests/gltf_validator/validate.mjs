// node validate.mjs FILE.glb: prints the Khronos glTF validator's JSON report of FILE.glb on stdout.
import { readFile } from "node:fs/promises";
import validator from "gltf-validator";

const path = process.argv[2];
const data = new Uint8Array(await readFile(path));
const report = await validator.validateBytes(data, { uri: path, maxIssues: 0 });
process.stdout.write(JSON.stringify(report));
