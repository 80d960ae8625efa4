// A decoded message as plain JSON-able values: typed arrays (float64[], uint8[]) as arrays,
// bigints (64-bit fields) as decimal strings; shared by check_mcap.cjs and dump_mcap.cjs.
"use strict";

function plain(value) {
  if (typeof value === "bigint") return value.toString();
  if (ArrayBuffer.isView(value)) return Array.from(value);
  if (Array.isArray(value)) return value.map(plain);
  if (value !== null && typeof value === "object") {
    const out = {};
    for (const key of Object.keys(value)) out[key] = plain(value[key]);
    return out;
  }
  return value;
}

module.exports = { plain };
