// The command-line contract of DESIGN §7, checked for every tool CMake builds (ICHEAT_TOOLS).
#include <gtest/gtest.h>

#include <map>

#include "core/cli.h"
#include "tool_runner.h"

using namespace icheat::test;

namespace {

// What each tool needs for the contract checks; a new tool is added here, in one place.
struct ToolContract {
  // Arguments that make a command line valid apart from its input (e.g. a required -o);
  // "{out}" is replaced by a path in a fresh temporary directory.
  std::vector<std::string> output_args;
  std::string wrong_kind_input;  // an existing file the tool must reject as an input
  std::string wrong_kind_fact;   // a fragment of the fact it must give
};

const std::map<std::string, ToolContract>& contracts() {
  static const std::map<std::string, ToolContract> table = {
      {"inspect", {{}, fixture("not_a_container.txt"), "bad magic"}},
      {"precompute-transport", {{"--make-gather", "-o", "{out}/shot.gather"}, fixture("good.gather"), "not a glTF"}},
      {"render-final", {{"-o", "{out}/frame.exr"}, fixture("good.gather"), "not a glTF"}},
      // The input under test is the fourth positional, the edit specification.
      {"apply-edit",
       {{"-o", "{out}/k.edit", std::string(ICHEAT_SOURCE_DIR) + "/scenes/cornell/cornell.gltf", fixture("good.gather"),
         fixture("good.gather")},
        fixture("good.gather"),
        "invalid JSON"}},
      {"compress-edits", {{"-o", "{out}/k.cedit"}, fixture("good.gather"), "expected kind 'edit'"}},
      // The input under test is the third positional, FRAME.transport; a gather set there is the wrong kind.
      {"relight",
       {{"-o", "{out}/preview.exr", std::string(ICHEAT_SOURCE_DIR) + "/scenes/cornell/cornell.gltf",
         fixture("good.gather")},
        fixture("good.gather"),
        "expected kind 'transport'"}},
      // The input under test is the fourth positional, the first key; a gather set there is the wrong kind.
      {"interp-keys",
       {{"-o", "{out}/f.cedit", std::string(ICHEAT_SOURCE_DIR) + "/scenes/cornell/cornell.gltf", fixture("good.gather"),
         fixture("good.gather")},
        fixture("good.gather"),
        "expected kind 'cedit'"}},
  };
  return table;
}

class CliContract : public ::testing::TestWithParam<std::string> {
 protected:
  void SetUp() override {
    auto it = contracts().find(GetParam());
    ASSERT_NE(it, contracts().end()) << "add tool '" << GetParam() << "' to the table in " << __FILE__;
    contract_ = it->second;
  }
  // The tool's valid-apart-from-input arguments followed by `input`.
  std::vector<std::string> with_input(const std::string& input) const {
    std::vector<std::string> args;
    for (std::string arg : contract_.output_args) {
      if (auto at = arg.find("{out}"); at != std::string::npos) arg.replace(at, 5, out_.path());
      args.push_back(arg);
    }
    args.push_back(input);
    return args;
  }
  const std::string& tool() const { return GetParam(); }
  ToolContract contract_;
  TempDir out_;
};

std::string param_name(const ::testing::TestParamInfo<std::string>& info) {
  std::string name = info.param;
  for (char& c : name)
    if (!std::isalnum(static_cast<unsigned char>(c))) c = '_';
  return name;
}

bool has_line_starting(const std::string& text, const std::string& prefix) {
  for (auto& line : lines_of(text))
    if (line.rfind(prefix, 0) == 0) return true;
  return false;
}

}  // namespace

TEST_P(CliContract, NoArgumentsIsAUsageError) {
  RunResult r = run_tool(tool(), {});
  EXPECT_EQ(r.exit_code, 2) << r.err;
  EXPECT_TRUE(has_line_starting(r.err, tool() + ": error: ")) << r.err;
}

TEST_P(CliContract, HelpGoesToStdoutAndListsExitCodes) {
  RunResult r = run_tool(tool(), {"--help"});
  EXPECT_EQ(r.exit_code, 0) << r.err;
  EXPECT_NE(r.out.find("Usage"), std::string::npos) << r.out;
  EXPECT_NE(r.out.find("Exit codes"), std::string::npos) << r.out;
  for (const char* code : {"0  success", "1  runtime failure", "2  usage error", "3  invalid", "4  a requested check"})
    EXPECT_NE(r.out.find(code), std::string::npos) << "--help does not list exit code '" << code << "'";
  EXPECT_EQ(r.err, "");
}

TEST_P(CliContract, VersionPrintsNameAndVersion) {
  RunResult r = run_tool(tool(), {"--version"});
  EXPECT_EQ(r.exit_code, 0) << r.err;
  EXPECT_NE(r.out.find(tool()), std::string::npos) << r.out;
  EXPECT_NE(r.out.find(icheat::toolchain_version()), std::string::npos) << r.out;
}

TEST_P(CliContract, UnknownOptionIsAUsageError) {
  RunResult r = run_tool(tool(), {"--no-such-option"});
  EXPECT_EQ(r.exit_code, 2) << r.err;
  EXPECT_TRUE(has_line_starting(r.err, tool() + ": error: ")) << r.err;
}

TEST_P(CliContract, MissingInputIsInvalidInputNamingTheFile) {
  RunResult r = run_tool(tool(), with_input("does/not/exist"));
  EXPECT_EQ(r.exit_code, 3) << r.err;
  EXPECT_TRUE(has_line_starting(r.err, tool() + ": error: does/not/exist: no such file")) << r.err;
  EXPECT_TRUE(out_.entries().empty()) << "a failing tool left output behind";
}

TEST_P(CliContract, WrongKindOfInputIsInvalidInput) {
  RunResult r = run_tool(tool(), with_input(contract_.wrong_kind_input));
  EXPECT_EQ(r.exit_code, 3) << r.err;
  // "file: fact", or "file:line:column: fact" for JSON inputs (DESIGN §7).
  EXPECT_TRUE(has_line_starting(r.err, tool() + ": error: " + contract_.wrong_kind_input + ":")) << r.err;
  EXPECT_NE(r.err.find(contract_.wrong_kind_fact), std::string::npos) << r.err;
  EXPECT_TRUE(out_.entries().empty()) << "a failing tool left output behind";
}

INSTANTIATE_TEST_SUITE_P(AllTools, CliContract, ::testing::ValuesIn(all_tools()), param_name);
