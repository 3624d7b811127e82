/* The command line's one option parser and its one message style. A command is
   a table: its operands and one row per option (name, kind, where the value
   goes, help text). lc_cli_parse reads argv against the table, lc_cli_print_usage
   prints usage from it, and every failure is one line "lodcast: ..." on stderr:
   exit status 2 for bad usage, 1 for a failure of the world. */
#ifndef LC_CLI_OPTIONS_H
#define LC_CLI_OPTIONS_H

#include <float.h>
#include <stddef.h>
#include <stdio.h>

/* What an option's value is and the type it is stored as. */
typedef enum lc_CliKind {
  LC_CLI_FLAG,   /* int, set to 1; takes no value */
  LC_CLI_INT,    /* int: a whole decimal in [lo, hi] */
  LC_CLI_U32,    /* uint32_t: a whole decimal in [lo, hi] */
  LC_CLI_U64,    /* uint64_t: any whole decimal 0..2^64-1 (lo, hi unused) */
  LC_CLI_DOUBLE, /* double: a finite number in [lo, hi] */
  LC_CLI_STRING, /* const char *: the word itself, kept in argv */
  LC_CLI_TRIPLE, /* double[3]: "x,y,z", each finite and in [lo, hi] */
  LC_CLI_DIMS,   /* uint32_t[3]: "X,Y,Z", whole, each in [lo, hi] */
  LC_CLI_SIZE,   /* uint32_t[2]: "WxH", whole, each in [lo, hi] */
  LC_CLI_ENUM,   /* int: what the row's parse function makes of the word */
  LC_CLI_PAIR,   /* double[2]: "a,b", each finite and in [lo, hi] */
  LC_CLI_QUAD    /* double[4]: "a,b,c,d", each finite and in [lo, hi] */
} lc_CliKind;

/* Bounds for numeric rows: lo = LC_CLI_POSITIVE means "greater than zero";
   +-LC_CLI_UNBOUNDED means no bound on that side; a row's hi_open makes hi
   itself out of range. Whole kinds store only values in [lo, hi], so a word
   too large for the type is out of range, never wrapped. */
#define LC_CLI_POSITIVE DBL_MIN
#define LC_CLI_UNBOUNDED DBL_MAX

/* One option. Its value is stored at `offset` bytes into the command's
   argument struct (offsetof), in the kind's type, only when it parses. */
typedef struct lc_CliOption {
  const char *name;  /* "--block", "-o"; a row with a NULL name ends the table */
  lc_CliKind kind;
  size_t offset;
  const char *value; /* the value's name in usage: "N", "x,y,z", "nb|ii"; NULL for flags */
  const char *help;  /* one line for `lodcast help COMMAND` */
  double lo, hi;     /* numeric kinds: the range of each component */
  int hi_open;       /* the value must be below hi: [lo, hi) or (0, hi) */
  int (*parse)(const char *word, int *out); /* LC_CLI_ENUM: 0 and *out, or -1 */
  int required;      /* the command cannot run without it */
  int optional_value; /* the value may be left out (the field keeps its default): the next word is
                         the value only when it starts with a digit or a point */
} lc_CliOption;

/* A command: what usage shows and what runs it. */
typedef struct lc_CliCommand {
  const char *name;            /* "render" */
  const char *operands;        /* as usage shows them: "FILE.lcv", "A.png B.png" */
  int min_operands, max_operands;
  const char *summary;         /* one line: what the command does */
  const lc_CliOption *options; /* ended by a row with a NULL name; at most LC_CLI_MAX_OPTIONS */
  const char *notes;           /* more lines for `lodcast help COMMAND`, or NULL */
  /* Runs the command on the words after its name; returns the exit status. */
  int (*run)(int argc, char **argv);
} lc_CliCommand;

#define LC_CLI_MAX_OPTIONS 32
#define LC_CLI_MAX_OPERANDS 4

/* What lc_cli_parse found besides the stored values. */
typedef struct lc_CliParsed {
  const char *operands[LC_CLI_MAX_OPERANDS]; /* the words that are not options, in order */
  int noperands;
  int given[LC_CLI_MAX_OPTIONS]; /* per option row: 1 + the argv index of its last use; 0 when absent */
} lc_CliParsed;

/* lc_cli_parse's "go on": the command should run. */
#define LC_CLI_PROCEED (-1)

/* Parses argv (the words after the command's name) against cmd's table into
   args (the struct the rows' offsets point into, holding the defaults) and
   out. Returns LC_CLI_PROCEED when the command should run; 0 after printing
   the command's usage on stdout for --help or -h; 2 after one usage line on
   stderr for an unknown option, a missing or malformed value, too few or too
   many operands, or a required option left out. A value that does not parse
   leaves its field as it was; earlier fields may have been stored. */
int lc_cli_parse(const lc_CliCommand *cmd, int argc, char **argv, void *args, lc_CliParsed *out);

/* Where option `name` of cmd was last given: 1 + its argv index, so the later
   of two options has the larger number; 0 when it was not. `name` must be a
   row of cmd's table. */
int lc_cli_given(const lc_CliCommand *cmd, const lc_CliParsed *p, const char *name);

/* Prints cmd's usage to out: one synopsis line (wrapped), and with `detailed`
   also the summary, one line per option with its help, and the notes. */
void lc_cli_print_usage(FILE *out, const lc_CliCommand *cmd, int detailed);

/* Bad usage: prints "lodcast: CMD: MESSAGE (see 'lodcast help CMD')" on
   stderr (without "CMD: " when cmd is NULL) and returns the exit status 2. */
int lc_cli_usage_error(const char *cmd, const char *fmt, ...) __attribute__((format(printf, 2, 3)));

/* A failure of the world (a missing or bad file, a device): prints
   "lodcast: CMD: MESSAGE" on stderr and returns the exit status 1. */
int lc_cli_failure(const char *cmd, const char *fmt, ...) __attribute__((format(printf, 2, 3)));

/* 1 when the program runs quiet: `lodcast --quiet COMMAND ...`, which sets
   $LODCAST_QUIET=1 (read there, so a script's Lua state sees it too); then no
   command draws a progress bar. */
int lc_cli_quiet(void);

#endif
