// Resolve Foxglove message paths against the message definitions that @foxglove/rosmsg builds
// from the schema text a channel advertises (the definitions the app's panels walk).
//
//   node layout_paths.mjs INPUT.json
//
// INPUT: {"schemas": {topic: {"name": "pkg/msg/Type", "text": ros2msg schema}}, "paths": [path]}.
// A path is /topic, then any of .field, [index], [:] and {field==value} filters, e.g.
// /gear/state{mesh_name==$mesh}.dte[:]. Prints one JSON line: {path: {type, isArray} or {error}}.
import { readFileSync } from "node:fs";

import { parse } from "@foxglove/rosmsg";

const PRIMITIVES = new Set(["bool", "int8", "uint8", "int16", "uint16", "int32", "uint32", "int64", "uint64",
  "float32", "float64", "string", "wstring", "byte", "char", "time", "duration"]);
const TOKEN = /^(?:\.(\w+)|\[(:|-?\d+)\]|\{(\w+)==([^}]+)\})/;

function resolve(path, parsed) {
  const m = /^(\/[\w/]+?)(?=[.{[]|$)/.exec(path);
  if (!m) return { error: "no topic name" };
  const defs = parsed[m[1]];
  if (!defs) return { error: `topic ${m[1]} has no advertised schema` };
  const byName = new Map(defs.filter((d) => d.name).map((d) => [d.name, d]));
  let def = defs[0];              // the top-level definition comes first
  let type = null;
  let isArray = false;
  let rest = path.slice(m[0].length);
  const fieldsOf = () => def.definitions.filter((f) => !f.isConstant);
  while (rest.length > 0) {
    const t = TOKEN.exec(rest);
    if (!t) return { error: `cannot parse from ${JSON.stringify(rest)}` };
    const [, field, index, filterField] = t;
    if (field !== undefined || filterField !== undefined) {
      const name = field ?? filterField;
      if (isArray || def === null) return { error: `.${name} on ${type}${isArray ? "[]" : ""}` };
      const f = fieldsOf().find((x) => x.name === name);
      if (!f) return { error: `${type ?? "top level"} has no field ${name}` };
      if (filterField !== undefined) {
        if (f.isComplex || f.isArray) return { error: `filter on the non-scalar ${name}` };
      } else {
        type = f.type;
        isArray = Boolean(f.isArray);
        def = f.isComplex ? byName.get(f.type) ?? null : null;
        if (f.isComplex && def === null) return { error: `no definition of ${f.type} in the schema` };
        if (!f.isComplex && !PRIMITIVES.has(f.type)) return { error: `unknown primitive ${f.type}` };
      }
    } else {
      if (!isArray) return { error: `[${index}] on the non-array ${type}` };
      isArray = false;
    }
    rest = rest.slice(t[0].length);
  }
  return { type: type ?? "message", isArray };
}

const input = JSON.parse(readFileSync(process.argv[2], "utf8"));
const parsed = {};
const out = {};
for (const [topic, schema] of Object.entries(input.schemas)) {
  try {
    parsed[topic] = parse(schema.text, { ros2: true });
  } catch (err) {
    out[`schema of ${topic}`] = { error: String(err.message ?? err) };
  }
}
for (const path of input.paths) out[path] = resolve(path, parsed);
console.log(JSON.stringify(out));
