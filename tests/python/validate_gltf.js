// Validate glTF/GLB files with the Khronos glTF validator (npm package gltf-validator).
// Usage: node validate_gltf.js FILE...   Prints one JSON report per file, one per line:
// {"file", "numErrors", "numWarnings", "numInfos", "numHints", "messages", "info"}.
// Exits 0 when it could validate every file (whatever they contain), 2 on a usage or load error.
"use strict";
const fs = require("fs");
const path = require("path");

let validator;
try {
    validator = require(path.join(__dirname, "node_modules", "gltf-validator"));
} catch (e) {
    console.error("gltf-validator is not installed: run scripts/setup-test-tools.sh (" + e.message + ")");
    process.exit(2);
}

async function main(files) {
    if (files.length === 0) {
        console.error("usage: node validate_gltf.js FILE...");
        process.exit(2);
    }
    for (const file of files) {
        const bytes = new Uint8Array(fs.readFileSync(file));
        const report = await validator.validateBytes(bytes, {
            uri: path.basename(file),
            maxIssues: 100,
            externalResourceFunction: (uri) => Promise.reject(new Error("no external resources: " + uri)),
        });
        const i = report.issues;
        console.log(JSON.stringify({
            file,
            validatorVersion: report.validatorVersion,
            numErrors: i.numErrors,
            numWarnings: i.numWarnings,
            numInfos: i.numInfos,
            numHints: i.numHints,
            messages: i.messages,
            info: report.info,
        }));
    }
}

main(process.argv.slice(2)).catch((e) => {
    console.error("validation failed to run: " + (e && e.stack ? e.stack : e));
    process.exit(2);
});
