// cotreg: command-line entry. Each subcommand is in its own cmd_<name>.cc.
#include <iostream>
#include <new>
#include <vector>

#include "common/check.h"
#include "common/malloc_tuning.h"
#include "common/process_init.h"
#include "pipeline/cli/cli_common.h"
#include "pipeline/io/file_util.h"

namespace cotreg {
Subcommand cli_add_register(CLI::App& root);
Subcommand cli_add_eval(CLI::App& root);
Subcommand cli_add_demo(CLI::App& root);
Subcommand cli_add_convert(CLI::App& root);
Subcommand cli_add_ransac(CLI::App& root);
Subcommand cli_add_train(CLI::App& root);
Subcommand cli_add_crops(CLI::App& root);
Subcommand cli_add_retune(CLI::App& root);
}  // namespace cotreg

int main(int argc, char** argv) {
  using namespace cotreg;
  ignore_file_size_signal();  // a write past `ulimit -f` fails with a message
                              // (common/process_init.h)
  tune_malloc_for_tensors();  // reuse the pages of freed tensors (common/malloc_tuning.h)
  CLI::App root{"cotreg: point-cloud registration (classical FPFH + RANSAC, and the learned COTReg model)"};
  root.require_subcommand(1);
  std::vector<Subcommand> subs = {cli_add_register(root), cli_add_eval(root), cli_add_demo(root), cli_add_convert(root),
                                 cli_add_ransac(root), cli_add_train(root), cli_add_crops(root), cli_add_retune(root)};
  // --help: 0; a bad command line (an unknown subcommand, option or value): kExitUsage.
  if (const std::optional<int> code = cli_parse(root, argc, argv)) return *code;
  for (const Subcommand& s : subs) {
    if (!s.app->parsed()) continue;
    try {
      return s.run(io_command_line(argc, argv));
    } catch (const std::bad_alloc&) {  // what() is only "std::bad_alloc"
      std::cerr << "cotreg " << s.app->get_name()
                << ": error: out of memory (an input larger than this machine holds, or a size the "
                   "checks did not bound: please report it with the input)\n";
      return kExitError;
    } catch (const std::exception& e) {
      std::cerr << "cotreg " << s.app->get_name() << ": error: " << e.what() << "\n";
      return kExitError;
    }
  }
  return kExitUsage;
}
