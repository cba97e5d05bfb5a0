// relight --serve: request parsing, the loaded edit's cache, replies.
#include "relight/serve.h"

#include <sys/stat.h>

#include <istream>
#include <ostream>
#include <sstream>

#include "core/cli.h"
#include "core/error.h"
#include "core/stopwatch.h"
#include "io/container.h"

namespace icheat {

ServeRequest parse_serve_request(const nlohmann::json& line) {
  if (!line.is_object()) throw UsageError("a request is a JSON object, got " + std::string(line.type_name()));
  ServeRequest r;
  for (const auto& [key, value] : line.items()) {
    if (key == "id") {
      r.id = value;
    } else if (key == "output") {
      if (!value.is_string() || value.get<std::string>().empty())
        throw UsageError("\"output\" must be a non-empty string (the EXR to write)");
      r.output = value.get<std::string>();
    } else if (key == "png") {
      if (!value.is_null() && (!value.is_string() || value.get<std::string>().empty()))
        throw UsageError("\"png\" must be a non-empty string or null");
      if (value.is_string()) r.png = value.get<std::string>();
    } else if (key == "edit") {
      if (!value.is_null() && (!value.is_string() || value.get<std::string>().empty()))
        throw UsageError("\"edit\" must be an edit file's path or null");
      if (value.is_string()) r.edit = value.get<std::string>();
    } else if (key == "light") {
      if (!value.is_array()) throw UsageError("\"light\" must be an array of \"NAME:field=value\" strings");
      for (const auto& l : value) {
        if (!l.is_string()) throw UsageError("\"light\" must be an array of \"NAME:field=value\" strings");
        r.lights.push_back(l.get<std::string>());
      }
    } else {
      throw UsageError("unknown request field \"" + key + "\" (known: id, output, light, edit, png)");
    }
  }
  if (r.output.empty()) throw UsageError("a request needs \"output\" (the EXR to write)");
  return r;
}

std::string serve_command_line(const std::string& base, const ServeRequest& r) {
  std::string line = base;
  if (!r.edit.empty()) line += " --edit " + r.edit;
  for (const auto& l : r.lights) line += " --light " + l;
  line += " -o " + r.output;
  if (!r.png.empty()) line += " --png " + r.png;
  return line;
}

nlohmann::json relight_metadata(const ShotInputs& in, const std::string& tool, const std::string& command_line,
                                LightUnits light_units, const RelightOptions& options, const std::string& edit_path,
                                const std::string& edit_hash, int bounces_run) {
  nlohmann::json metadata = {{"icheat:tool", tool},
                             {"icheat:version", toolchain_version()},
                             {"icheat:command_line", command_line},
                             {"icheat:scene", in.scene_path},
                             {"icheat:scene_hash", in.scene_hash},
                             {"icheat:light_units", light_units_name(light_units)},
                             {"icheat:" + content_hash_key("gather"), in.gather_hash},
                             {"icheat:" + content_hash_key("transport"), in.transport_hash},
                             {"icheat:frame", in.frame_number},
                             {"icheat:bounces", options.bounces},
                             {"icheat:bounces_run", bounces_run},
                             {"icheat:seed", std::to_string(options.seed)}};
  if (!edit_path.empty()) {
    metadata["icheat:edit"] = edit_path;
    metadata["icheat:" + content_hash_key("edit")] = edit_hash;
  }
  return metadata;
}

namespace {

// The words of a space-joined command line (Tool::command_line) without `word`.
std::string without_word(const std::string& line, const std::string& word) {
  std::istringstream words(line);
  std::string w, out;
  while (words >> w) {
    if (w == word) continue;
    if (!out.empty()) out += ' ';
    out += w;
  }
  return out;
}

}  // namespace

RelightServer::RelightServer(ShotInputs& in, Relighter& relighter, std::string tool, const std::string& command_line,
                             LightUnits light_units, RelightOptions options, bool overridden, ServeWriter writer)
    : in_(in),
      relighter_(relighter),
      tool_(std::move(tool)),
      base_command_line_(without_word(command_line, "--serve")),
      light_units_(light_units),
      options_(options),
      overridden_(overridden),
      writer_(std::move(writer)),
      base_lights_(in.frame->lights) {}

nlohmann::json RelightServer::serve(const ServeRequest& request) {
  auto start = Clock::now();
  std::vector<PunctualLight> lights = base_lights_;
  std::vector<LightOverride> overrides;
  for (const auto& text : request.lights) overrides.push_back(parse_light_override(text));
  apply_light_overrides(lights, overrides, in_.scene_path);

  double update_seconds = 0.0;
  const ShotEdit* edit = nullptr;
  if (!request.edit.empty()) {
    // The same file unchanged (size and modification time) keeps its matrix update; anything else is loaded anew.
    struct stat st {};
    if (::stat(request.edit.c_str(), &st) != 0) throw InputError(request.edit, "no such file");
    std::int64_t mtime = std::int64_t(st.st_mtim.tv_sec) * 1000000000 + st.st_mtim.tv_nsec;
    if (!loaded_ || loaded_->path != request.edit || loaded_->size != st.st_size || loaded_->mtime_ns != mtime) {
      Loaded next;
      next.path = request.edit;
      next.size = st.st_size;
      next.mtime_ns = mtime;
      next.edit = std::make_unique<ShotEdit>(load_shot_edit(in_, request.edit));
      auto prepare = Clock::now();
      next.prepared = relighter_.prepare_edit(&next.edit->data);
      update_seconds = seconds_since(prepare);
      // The previous edit is released only now: a failed load keeps it.
      relighter_.use_edit(nullptr);
      loaded_ = std::move(next);
    }
    edit = loaded_->edit.get();
    if (edit->data.header.value("lighting_dependent", false) && (overridden_ || !overrides.empty()))
      warn(request.edit + ": has lighting-dependent operations derived under the scene's own lights; with light "
           "overrides they are not recomputed (re-run apply-edit under the new lighting for the exact edit)");
  }

  in_.frame->lights = lights;
  relighter_.use_edit(edit ? loaded_->prepared : nullptr);
  RelightImage image = relighter_.relight();
  nlohmann::json metadata = relight_metadata(in_, tool_, serve_command_line(base_command_line_, request),
                                             light_units_, options_, request.edit, edit ? edit->hash : "",
                                             image.bounces);
  writer_(request, image, metadata);
  nlohmann::json reply = {{"id", request.id}, {"ok", true}, {"output", request.output}};
  if (!request.png.empty()) reply["png"] = request.png;
  if (update_seconds > 0) reply["matrix_update_seconds"] = update_seconds;
  // The relighting alone (direct light, B(g), bounces, products), without loading an edit or writing the files.
  reply["relight_seconds"] = image.timings.total();
  reply["seconds"] = seconds_since(start);
  return reply;
}

nlohmann::json RelightServer::handle(const std::string& line, std::size_t line_number) {
  nlohmann::json id;
  auto failure = [&](int code, const std::string& message) {
    return nlohmann::json{{"id", id}, {"ok", false}, {"code", code}, {"error", message}};
  };
  try {
    nlohmann::json parsed;
    try {
      parsed = nlohmann::json::parse(line);
    } catch (const nlohmann::json::parse_error& e) {
      throw UsageError("stdin line " + std::to_string(line_number) + ": not JSON: " + e.what());
    }
    if (parsed.is_object() && parsed.contains("id")) id = parsed["id"];
    return serve(parse_serve_request(parsed));
  } catch (const Error& e) {
    return failure(int(e.code()), e.describe());
  } catch (const std::bad_alloc&) {
    return failure(int(ExitCode::RuntimeFailure), "out of memory");
  } catch (const std::exception& e) {
    return failure(int(ExitCode::RuntimeFailure), e.what());
  }
}

void RelightServer::run(std::istream& input, std::ostream& out) {
  std::string line;
  std::size_t number = 0;
  while (std::getline(input, line)) {
    ++number;
    if (line.find_first_not_of(" \t\r") == std::string::npos) continue;  // blank lines are not requests
    nlohmann::json reply = handle(line, number);
    out << reply.dump(-1, ' ', false, nlohmann::json::error_handler_t::replace) << '\n' << std::flush;
    if (!out) throw RuntimeError("stdout", "cannot write the reply");
  }
}

}  // namespace icheat
