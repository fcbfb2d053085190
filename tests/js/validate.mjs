// Runs the Khronos glTF validator on each file given and prints one JSON
// line per file: its path, the counts per severity and the issue codes
// with their pointers. External buffers and images are read from the
// file's folder. Exit status 2 when a file cannot be read.
import validator from 'gltf-validator';
import { readFile } from 'node:fs/promises';
import path from 'node:path';

for (const file of process.argv.slice(2)) {
  let bytes;
  try {
    bytes = new Uint8Array(await readFile(file));
  } catch (e) {
    console.error(`${file}: ${e.message}`);
    process.exit(2);
  }
  const folder = path.dirname(file);
  const report = await validator.validateBytes(bytes, {
    uri: path.basename(file),
    maxIssues: 0,
    externalResourceFunction: (uri) =>
      readFile(path.join(folder, decodeURIComponent(uri))).then((b) => new Uint8Array(b)),
  });
  const issues = report.issues;
  console.log(JSON.stringify({
    file,
    errors: issues.numErrors,
    warnings: issues.numWarnings,
    infos: issues.numInfos,
    hints: issues.numHints,
    messages: issues.messages.map((m) => `${m.severity} ${m.code} ${m.pointer ?? ''} ${m.message}`),
  }));
}
