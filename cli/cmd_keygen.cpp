// amorph keygen: a new shared key for authenticated LCM control (--auth-key FILE on serve and
// sim). See runtime/node/include/amorph/node/auth.h and docs/lcm.md.
#include <cstdio>

#include "amorph/node/auth.h"
#include "args.h"
#include "commands.h"

namespace amorph::cli {

int run_keygen(int argc, char** argv) {
  ArgParser args("amorph keygen",
                 "Write a new random key for authenticated control: 32 bytes from the system's "
                 "random generator\n(libsodium), as 64 hex digits, in a new file of mode 0600.",
                 "Give the same file to 'amorph serve --auth-key FILE' and to every robot\n"
                 "('amorph sim --auth-key FILE'); copy it to robot computers over a channel you\n"
                 "trust. An existing file is never overwritten.");
  args.positional("FILE", "where to write the key (must not exist)");
  if (!args.parse(argc, argv)) return args.exit_code();
  const std::string path = args.positional_value(0);
  const std::string error = node::write_key_file(path);
  if (!error.empty()) {
    std::fprintf(stderr, "amorph keygen: %s\n", error.c_str());
    return 1;
  }
  std::printf("%s: new key (mode 0600)\n", path.c_str());
  return 0;
}

}  // namespace amorph::cli
