#pragma once
// The JSON files kdsm writes (manifest.json, build.json, table1.json, split.json, …) are
// built as nlohmann_json values, one way everywhere: keys in the order they are set
// (ordered_json), strings escaped by the library (every control character; bytes that are
// not UTF-8, as a path on a filesystem that allows them, become U+FFFD rather than an
// invalid file), and measured numbers rounded to a few significant digits where a reader
// wants 1.2 rather than 1.2000000000000002.
#include <nlohmann/json.hpp>

#include <string>

namespace kdsm::io {

using Json = nlohmann::ordered_json;

// The text of a value: one line (indent < 0) or indented by `indent` spaces. The second
// form is for values whose keys are sorted (nlohmann::json: the model file's header and
// the network's architecture, whose bytes stay as they were).
std::string json_text(const Json& value, int indent = -1);
std::string json_text(const nlohmann::json& value, int indent = -1);

// v to `digits` significant digits (as printf's %.*g), so the file shows the number a
// person set or measured; non-finite values become null (JSON has no NaN).
Json json_round(double v, int digits = 6);

// An object written earlier by json_text (a field carried as text, e.g. in a .kdsm file or
// dataset.txt), parsed back to be nested in another; "" gives an empty object. Throws
// nlohmann::json::parse_error on text that is not JSON.
Json json_object_of(const std::string& text);

}  // namespace kdsm::io
