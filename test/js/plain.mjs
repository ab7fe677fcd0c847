// Decoded ROS messages as plain JSON values, so the Python side can compare them field by
// field with its own decode: typed arrays become arrays, 64-bit integers (BigInt) become
// numbers when exact and decimal strings otherwise. JSON has no literal for non-finite
// floats: toJson() writes them as NaN, Infinity and -Infinity, which Python's json reads.
const NON_FINITE = "\u0000nonfinite:";

export function plain(value) {
  if (typeof value === "bigint") {
    return Number.isSafeInteger(Number(value)) ? Number(value) : value.toString();
  }
  if (typeof value === "number") {
    if (!Number.isFinite(value)) return `${NON_FINITE}${value}`;
    return value;
  }
  if (ArrayBuffer.isView(value)) return Array.from(value, plain);
  if (Array.isArray(value)) return value.map(plain);
  if (value !== null && typeof value === "object") {
    const out = {};
    for (const [k, v] of Object.entries(value)) out[k] = plain(v);
    return out;
  }
  return value;
}

export function toJson(value) {
  return JSON.stringify(value).replace(/"\\u0000nonfinite:(NaN|Infinity|-Infinity)"/g, "$1");
}
