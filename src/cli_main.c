/* The lodcast program: dispatches to the commands of cli_commands.h by name,
   runs Lua scripts, and prints usage, the version and the data paths. */
#include <signal.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "cli_commands.h"
#include "lua_run.h"
#include "paths.h"

#define LODCAST_VERSION "0.1.0"

static const lc_CliOption no_options[] = {{NULL}};

static int run_paths(int argc, char **argv);

static const lc_CliCommand paths_command = {
  .name = "paths",
  .operands = "",
  .summary = "Prints where the kernels and the Lua library are found ($LODCAST_DATA, PREFIX/share/lodcast, "
             "or the source tree).",
  .options = no_options,
  .run = run_paths,
};

static const lc_CliCommand *const commands[] = {&lc_cli_prep,   &lc_cli_info, &lc_cli_export, &lc_cli_render,
                                                &lc_cli_tfplot, &lc_cli_diff, &paths_command};

static int run_paths(int argc, char **argv)
{
  lc_CliParsed p;
  int status = lc_cli_parse(&paths_command, argc, argv, NULL, &p);
  if (status != LC_CLI_PROCEED) return status;
  char dir[4096];
  if (lc_data_dir(dir, sizeof dir) != 0)
    return lc_cli_failure("paths", "cannot find the kernels and Lua library (set LODCAST_DATA)");
  printf("kernels: %s/kernels\nlua: %s/lua\n", dir, dir);
  return 0;
}

static const lc_CliCommand *find_command(const char *name)
{
  for (size_t i = 0; i < sizeof commands / sizeof commands[0]; i++)
    if (strcmp(commands[i]->name, name) == 0) return commands[i];
  return NULL;
}

static void print_usage(void)
{
  puts("usage: lodcast COMMAND ...");
  for (size_t i = 0; i < sizeof commands / sizeof commands[0]; i++) lc_cli_print_usage(stdout, commands[i], 0);
  puts("  SCRIPT.lua [args...]   run a Lua script (also: script FILE [args...])\n"
       "  --quiet COMMAND ...    any of these without progress bars (scripts see lodcast.quiet)\n"
       "  version\n"
       "  help [COMMAND]         this, or one command's options in full");
}

/* `help [COMMAND]`. */
static int run_help(int argc, char **argv)
{
  if (argc == 0) {
    print_usage();
    return 0;
  }
  const lc_CliCommand *cmd = find_command(argv[0]);
  if (argc > 1 || !cmd) return lc_cli_usage_error(NULL, "help takes one command name, not '%s'", argv[argc - 1]);
  lc_cli_print_usage(stdout, cmd, 1);
  return 0;
}

static int is_lua_file(const char *name)
{
  size_t len = strlen(name);
  return len > 4 && strcmp(name + len - 4, ".lua") == 0;
}

static int is_help(const char *word)
{
  return strcmp(word, "help") == 0 || strcmp(word, "--help") == 0 || strcmp(word, "-h") == 0;
}

/* The exit status of `lodcast NAME ARGS...`; argv[0] is NAME. */
static int dispatch(int argc, char **argv)
{
  const char *name = argv[0];
  if (is_lua_file(name)) return lc_run_script(argc, argv);
  if (strcmp(name, "script") == 0)
    return argc > 1 ? lc_run_script(argc - 1, argv + 1) : lc_cli_usage_error(NULL, "script needs FILE.lua");
  if (strcmp(name, "version") == 0 || strcmp(name, "--version") == 0) {
    printf("lodcast %s\n", LODCAST_VERSION);
    return 0;
  }
  if (is_help(name)) return run_help(argc - 1, argv + 1);
  const lc_CliCommand *cmd = find_command(name);
  if (!cmd) return lc_cli_usage_error(NULL, "unknown command '%s'", name);
  return cmd->run(argc - 1, argv + 1);
}

/* An interrupted prep, export or PNG save leaves no temporary file: remove
   them, then die of the signal as if there were no handler (SA_RESETHAND put
   the default back; the signal stays blocked until this returns). */
static void remove_temp_files_and_die(int sig)
{
  lc_remove_temp_files();
  raise(sig);
}

static void install_signal_handlers(void)
{
  struct sigaction sa = {.sa_handler = remove_temp_files_and_die, .sa_flags = SA_RESETHAND};
  sigemptyset(&sa.sa_mask);
  const int signals[] = {SIGINT, SIGTERM};
  for (size_t i = 0; i < sizeof signals / sizeof signals[0]; i++) {
    struct sigaction old;
    /* An ignored signal (nohup, a shell's background job) stays ignored. */
    if (sigaction(signals[i], NULL, &old) == 0 && old.sa_handler != SIG_IGN) sigaction(signals[i], &sa, NULL);
  }
}

int main(int argc, char **argv)
{
  /* `lodcast --quiet COMMAND ...`: no progress bars (lc_cli_quiet); scripts see lodcast.quiet */
  if (argc >= 2 && strcmp(argv[1], "--quiet") == 0) {
    setenv("LODCAST_QUIET", "1", 1);
    argv[1] = argv[0];
    argc--, argv++;
  }
  if (argc < 2) return lc_cli_usage_error(NULL, "no command");
  install_signal_handlers();
  /* A writer still open at exit (a script's video when it calls os.exit
     without closing it) never finished: its temporary file goes too. */
  atexit(lc_remove_temp_files);
  int status = dispatch(argc - 1, argv + 1);
  /* Results are on stdout: a full disk or a closed pipe is a failure too. */
  if (fflush(stdout) != 0 && status == 0) status = lc_cli_failure(NULL, "cannot write the results to stdout");
  return status;
}
