// cotreg convert DATASET OUT: writes any dataset layout as a pair list in our own format.
#include <iostream>

#include "pipeline/cli/cli_common.h"
#include "pipeline/io/datasets.h"
#include "pipeline/io/file_util.h"

namespace cotreg {

Subcommand cli_add_convert(CLI::App& root) {
  struct Args {
    std::string dataset, out;
  };
  auto args = std::make_shared<Args>();
  CLI::App* app = root.add_subcommand("convert", "write DATASET (any layout `eval` accepts) as a pair list: SOURCE TARGET T(16)");
  app->add_option("dataset", args->dataset, "dataset folder or pair list")->required();
  app->add_option("out", args->out, "output pair-list file")->required();
  return {app, [args](const std::string&) {
            const Dataset ds = dataset_open(args->dataset);
            std::vector<NamedPath> inputs;  // e.g. `convert DIR DIR/pairs.txt` would replace the list it reads
            for (const auto& f : ds.files) inputs.push_back({"a file of the dataset", f});
            for (const auto& e : ds.pairs) {
              inputs.push_back({"a source cloud of the dataset", e.source});
              inputs.push_back({"a target cloud of the dataset", e.target});
            }
            io_check_output_path(args->out, "convert OUT", inputs);
            pair_list_write(args->out, pair_list_rebase(ds.pairs, args->out));  // readable from anywhere
            std::cout << "wrote " << ds.pairs.size() << " pairs (" << ds.layout << ") to " << args->out << "\n";
            return kExitOk;
          }};
}

}  // namespace cotreg
