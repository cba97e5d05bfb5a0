// relight --serve: one process holds a frame's shot files and relights many frames, one JSON request per stdin line
// and one JSON reply per stdout line (the protocol is in the README and relight --help).
#pragma once

#include <functional>
#include <iosfwd>
#include <memory>
#include <nlohmann/json.hpp>
#include <optional>
#include <string>
#include <sys/types.h>
#include <vector>

#include "edit/shot_inputs.h"
#include "relight/engine.h"
#include "relight/light_overrides.h"

namespace icheat {

// One request line: {"id": any, "output": "frame.exr", "light": ["NAME:field=value", ...], "edit": "k.cedit" or
// null, "png": "frame.png"}. Only "output" is required.
struct ServeRequest {
  nlohmann::json id;                // echoed in the reply; null when the line has none
  std::string output, png;          // png empty: none
  std::vector<std::string> lights;  // --light texts, applied after the serve command line's own
  std::string edit;                 // empty: this frame is unedited
};
// UsageError (a reply with code 2) naming the field when `line` is not such an object.
ServeRequest parse_serve_request(const nlohmann::json& line);

// The command line of the one-shot relight that writes the same frame: `base` (serve's own, without --serve), then
// --edit, each --light, -o and --png, in that order. Recorded in the EXR, so a served frame's bytes are the
// one-shot run's.
std::string serve_command_line(const std::string& base, const ServeRequest& request);

// The metadata of every relight EXR (DESIGN §6: which inputs, which options).
nlohmann::json relight_metadata(const ShotInputs& in, const std::string& tool, const std::string& command_line,
                                LightUnits light_units, const RelightOptions& options, const std::string& edit_path,
                                const std::string& edit_hash, int bounces_run);

// Writes one frame's outputs (the EXR, and the PNG when request.png is set), all or nothing.
using ServeWriter = std::function<void(const ServeRequest& request, const RelightImage& image,
                                       const nlohmann::json& metadata)>;

class RelightServer {
 public:
  // `in.frame` carries the serve command line's light overrides; they are every request's starting lights.
  // `relighter` was made over `in` with no edit. `command_line` is serve's own (its --serve word is dropped for the
  // frames' command lines). The references must outlive the server.
  RelightServer(ShotInputs& in, Relighter& relighter, std::string tool, const std::string& command_line,
                LightUnits light_units, RelightOptions options, bool overridden, ServeWriter writer);

  // One request line to its reply (never throws for a bad line or a failed request: the reply says so).
  nlohmann::json handle(const std::string& line, std::size_t line_number);
  // Replies to every line of `in` on `out`, one line each, flushed; returns at end of input.
  void run(std::istream& in, std::ostream& out);

 private:
  nlohmann::json serve(const ServeRequest& request);

  ShotInputs& in_;
  Relighter& relighter_;
  std::string tool_, base_command_line_;
  LightUnits light_units_;
  RelightOptions options_;
  bool overridden_;  // the serve command line overrode lights
  ServeWriter writer_;
  std::vector<PunctualLight> base_lights_;
  // The loaded edit: kept, with its matrix update, until a request names another file (or this one changed).
  struct Loaded {
    std::string path;
    off_t size = 0;
    std::int64_t mtime_ns = 0;
    std::unique_ptr<ShotEdit> edit;
    std::shared_ptr<const PreparedEdit> prepared;
  };
  std::optional<Loaded> loaded_;
};

}  // namespace icheat
