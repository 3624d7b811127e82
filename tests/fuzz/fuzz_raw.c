/* Raw input through the command line: the input's first line is the
   options of `lodcast prep` (words split at blanks: --dims 4,4,4 --type u16
   --endian big --offset 8 --spacing 1,1,2 --range p1,p99 ...), the rest is
   the raw file. `prep` runs as the program runs it (lc_cli_prep: the option
   table, the raw source, the prep), with the output, one thread and no
   progress bar appended, and the brick file it writes is read back. */
#include "cli_commands.h"
#include "fuzz_common.h"

#define MAX_WORDS 48

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size)
{
  const uint8_t *nl = memchr(data, '\n', size);
  size_t head = nl ? (size_t)(nl - data) : size;
  size_t body = nl ? head + 1 : size;
  char *line = malloc(head + 1);
  if (!line) return 0;
  memcpy(line, data, head);
  line[head] = 0;
  const char *input = fuzz_write(0, "f.raw", data + body, size - body);
  const char *out = fuzz_path(1, "f.lcv");
  char *argv[MAX_WORDS + 8];
  int argc = 0;
  for (char *w = strtok(line, " \t\r"); w && argc < MAX_WORDS; w = strtok(NULL, " \t\r")) argv[argc++] = w;
  char *tail[] = {"-o", (char *)out, "--threads", "1", "--quiet", (char *)input};
  for (size_t i = 0; i < sizeof tail / sizeof *tail; i++) argv[argc++] = tail[i];
  argv[argc] = NULL;
  if (lc_cli_prep.run(argc, argv) == 0) fuzz_read_brick(out);
  unlink(out);
  free(line);
  return 0;
}
