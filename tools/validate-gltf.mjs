#!/usr/bin/env node
// Validates glTF / GLB files with the Khronos glTF validator (the `gltf-validator` npm package).
//
// Usage: node tools/validate-gltf.mjs FILE...
// Prints one JSON summary per file, {file, numErrors, numWarnings, numInfos, numHints, messages},
// as a JSON array on stdout, and exits with 1 if any file has an error (2 on a usage or read error).
// External buffers and images of a .gltf are loaded relative to the file.

import { readFile } from "node:fs/promises";
import path from "node:path";
import { createRequire } from "node:module";

const require = createRequire(import.meta.url);
const validator = require("gltf-validator");

const severities = ["error", "warning", "info", "hint"];

async function validate(file) {
  const bytes = await readFile(file);
  const report = await validator.validateBytes(new Uint8Array(bytes), {
    uri: path.basename(file),
    maxIssues: 0,
    writeTimestamp: false,
    externalResourceFunction: async (uri) =>
      new Uint8Array(await readFile(path.resolve(path.dirname(file), decodeURIComponent(uri)))),
  });
  const issues = report.issues ?? {};
  return {
    file,
    numErrors: issues.numErrors ?? 0,
    numWarnings: issues.numWarnings ?? 0,
    numInfos: issues.numInfos ?? 0,
    numHints: issues.numHints ?? 0,
    messages: (issues.messages ?? []).map((m) => ({
      code: m.code,
      severity: severities[m.severity] ?? String(m.severity),
      message: m.message,
      pointer: m.pointer,
    })),
  };
}

const files = process.argv.slice(2);
if (files.length === 0) {
  console.error("usage: node tools/validate-gltf.mjs FILE...");
  process.exit(2);
}

const summaries = [];
let failed = false;
for (const file of files) {
  try {
    const summary = await validate(file);
    summaries.push(summary);
    failed ||= summary.numErrors > 0;
  } catch (error) {
    console.error(`${file}: ${error}`);
    process.exitCode = 2;
    summaries.push({ file, numErrors: 1, numWarnings: 0, numInfos: 0, numHints: 0,
      messages: [{ code: "IO_ERROR", severity: "error", message: String(error) }] });
    failed = true;
  }
}
console.log(JSON.stringify(summaries, null, 2));
if (failed && !process.exitCode) {
  process.exitCode = 1;
}
