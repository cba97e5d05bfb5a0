// inspect: summarise, verify, dump and export any iCheat container file (DESIGN §6).
#include "core/cli.h"
#include "core/error.h"
#include "inspect/command.h"

int main(int argc, char** argv) {
  icheat::Tool tool("inspect",
                    "Summarise, verify, dump or export iCheat container files (.gather, .transport, .edit, .cedit).\n"
                    "Without a mode option, prints a summary per FILE: kind, version, size, JSON header and a\n"
                    "table of sections with checksums and value statistics. --json prints the summary, the\n"
                    "--verify results or a --section dump as JSON on stdout instead.");
  icheat::InspectOptions options;
  auto& app = tool.app();
  tool.add_inputs(options.files, "container files to inspect");
  auto* verify = app.add_flag("--verify", options.verify,
                              "only verify each FILE (magic, version, kind, sizes, checksums) and print 'FILE: ok'; "
                              "bad files are reported and the rest still checked; exit 3 if any was bad");
  auto* header = app.add_flag("--header", options.header, "print only the JSON header of one FILE");
  auto* section = app.add_option("--section", options.section, "dump (or with --export, export) the section NAME")
                      ->type_name("NAME");
  std::uint64_t row = 0;
  auto* row_option = app.add_option("--row", row, "only index I along the first axis of a 2D+ section")
                         ->type_name("I")
                         ->needs(section);
  auto* limit = app.add_option("--limit", options.limit,
                               "print at most N values of a dumped section, then say how many were omitted "
                               "(0 = all)")
                    ->type_name("N")
                    ->capture_default_str()
                    ->needs(section);
  auto* format = app.add_option("--export", options.export_format,
                                "write the --section (or --row) to -o OUT instead of printing it: csv (one line "
                                "per first-axis index), npy (numpy.load) or exr (float32; shape [h,w] gives "
                                "channel Y, [h,w,c] with c <= 4 gives R,G,B,A)")
                     ->type_name("FORMAT")
                     ->check(CLI::IsMember({"csv", "npy", "exr"}))
                     ->needs(section);
  auto* image = app.add_option("--image", options.image,
                               "write a per-pixel EXR of a per-row quantity to -o OUT: transport row_error, "
                               "row_energy, coefficients, row_source (1 = interpolated); edit/cedit d_magnitude, o_magnitude, coefficients, "
                               "row_error (cedit)")
                    ->type_name("QUANTITY");
  std::uint64_t decode_row = 0;
  auto* decode = app.add_option("--decode-row", decode_row,
                                "write row I decoded to gather-sample values as CSV to -o OUT (transport: view "
                                "sample I; edit/cedit: edited row I, D and O)")
                     ->type_name("I");
  auto* compare = app.add_flag("--compare", options.compare,
                               "FILE is two EXRs A B (beauty R,G,B): write -o OUT.png side by side, A | B | "
                               "|A - B| x 4, tone-mapped like --png (e.g. relight's preview | render-final's frame)");
  app.add_option("--exposure", options.exposure, "exposure in stops of the --compare PNG")
      ->capture_default_str()
      ->needs(compare);
  auto* output = tool.add_output(options.output, "the output file of --export, --image, --decode-row or --compare, written only "
                                 "if complete", false)
                     ->type_name("OUT");
  image->needs(output)->excludes(section)->excludes(decode);
  compare->needs(output)->excludes(image)->excludes(section)->excludes(decode);
  decode->needs(output)->excludes(section);
  format->needs(output);
  app.add_option("--kind", options.kind,
                 "require every FILE to be of kind K (gather, transport, edit, cedit, ...); another kind is "
                 "invalid input")
      ->type_name("K");
  verify->excludes(header)->excludes(section)->excludes(row_option)->excludes(limit)->excludes(format);
  header->excludes(section)->excludes(row_option)->excludes(limit)->excludes(format);
  limit->excludes(format);

  return tool.run(argc, argv, [&] {
    if (row_option->count()) options.row = row;
    if (decode->count()) options.decode_row = decode_row;
    if (!options.output.empty() && options.export_format.empty() && options.image.empty() && !options.decode_row &&
        !options.compare)
      throw icheat::UsageError("-o needs --export, --image, --decode-row or --compare");
    icheat::run_inspect(options, tool);
  });
}
