// Validates an AsyncAPI document with @asyncapi/parser (the reference
// parser: the AsyncAPI 3.0 JSON Schema, its rules, every $ref resolved).
// The payloads are JSON Schema draft 2020-12, which the parser leaves to
// schema parsers: the one registered here compiles each payload with Ajv's
// 2020-12 validator. Prints every diagnostic; exits 1 on any error or
// warning, or when the document does not parse.
// Usage: node check.cjs FILE
'use strict';
const { Parser, fromFile } = require('@asyncapi/parser');
const Ajv2020 = require('ajv/dist/2020').default;

const MIME = 'application/schema+json;version=2020-12';
const SEVERITY = ['error', 'warning', 'info', 'hint'];

function draft2020() {
  return {
    getMimeTypes: () => [MIME],
    async validate(input) {
      const ajv = new Ajv2020({ strict: true, strictRequired: false, allErrors: true });
      try {
        ajv.compile(input.data);
        return [];
      } catch (e) {
        return [{ message: `payload schema: ${e.message}`, path: input.path }];
      }
    },
    async parse(input) {
      return input.data;
    },
  };
}

async function main() {
  const file = process.argv[2];
  if (!file) {
    console.error('usage: node check.cjs FILE');
    return 2;
  }
  const parser = new Parser();
  parser.registerSchemaParser(draft2020());
  const { document, diagnostics } = await fromFile(parser, file).parse();
  let bad = 0;
  for (const d of diagnostics) {
    // The one info note: AsyncAPI 3.1 exists; handd's document is 3.0.
    if (d.code === 'asyncapi-latest-version') continue;
    console.log(`${SEVERITY[d.severity] || d.severity} ${d.code}: ${d.message} at ${JSON.stringify(d.path)}`);
    if (d.severity <= 1) bad += 1;
  }
  const channels = document ? document.channels().length : 0;
  const messages = document ? document.allMessages().length : 0;
  const operations = document ? document.operations().length : 0;
  console.log(`asyncapi parser: ${file}: ${document ? 'parsed' : 'did not parse'}, ` +
    `${channels} channels, ${operations} operations, ${messages} messages, ${bad} errors or warnings`);
  return document && bad === 0 ? 0 : 1;
}

main().then((code) => process.exit(code), (e) => {
  console.error(e);
  process.exit(1);
});
