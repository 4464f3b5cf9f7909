// commands.h — the commands of the `starref` program and the options each takes: the one place
// that says which flag belongs to which command. The usage text is made from it, and the program
// checks at start that it names every flag the command line defines, and only those.
#ifndef STARREF_CLIENT_CLI_COMMANDS_H_
#define STARREF_CLIENT_CLI_COMMANDS_H_

#include <string>
#include <vector>

#include "absl/status/status.h"
#include "absl/strings/string_view.h"

namespace starref {

struct CommandSpec {
  absl::string_view name;
  absl::string_view synopsis;            // the command with its required options, e.g. "estimate --ihdst F --ins F"
  absl::string_view purpose;             // one line
  absl::string_view example;             // one whole command line
  std::vector<absl::string_view> flags;  // in Abseil's spelling (time_scale), the program's own flags only
};

const std::vector<CommandSpec>& Commands();
// The options of every remote command that say how to reach the server (--server, TLS, token,
// deadline), in Abseil's spelling.
const std::vector<absl::string_view>& ConnectionFlags();
// Null for a name that is not a command.
const CommandSpec* FindCommand(absl::string_view name);

// "starref COMMAND [flags]" and a line per command.
std::string UsageText();

// `starref help COMMAND`: the synopsis, every option the command takes with its default, one example.
std::string CommandHelp(const CommandSpec& command);

// The flags given in `args` (argv after the spelling is normalised) that `command` does not take:
// InvalidArgument naming the first and the commands that do take it.
absl::Status CheckFlagsBelongTo(const CommandSpec& command, const std::vector<std::string>& args);

// Internal if a command names a flag the program does not define, or the program (its files under
// client/cli/) defines one no command names.
absl::Status CheckCommandTable();

}  // namespace starref

#endif  // STARREF_CLIENT_CLI_COMMANDS_H_
