#include "cli_options.h"

#include <assert.h>
#include <ctype.h>
#include <errno.h>
#include <math.h>
#include <stdarg.h>
#include <stdint.h>
#include <stdlib.h>
#include <string.h>

#define USAGE_COLUMNS 100

/* ---- messages ---- */

static void vreport(const char *cmd, const char *fmt, va_list ap, const char *tail)
{
  fputs("lodcast: ", stderr);
  if (cmd) fprintf(stderr, "%s: ", cmd);
  vfprintf(stderr, fmt, ap);
  fputs(tail, stderr);
  fputc('\n', stderr);
}

int lc_cli_usage_error(const char *cmd, const char *fmt, ...)
{
  char tail[96];
  snprintf(tail, sizeof tail, " (see 'lodcast help%s%s')", cmd ? " " : "", cmd ? cmd : "");
  va_list ap;
  va_start(ap, fmt);
  vreport(cmd, fmt, ap, tail);
  va_end(ap);
  return 2;
}

int lc_cli_failure(const char *cmd, const char *fmt, ...)
{
  va_list ap;
  va_start(ap, fmt);
  vreport(cmd, fmt, ap, "");
  va_end(ap);
  return 1;
}

/* ---- values ---- */

/* How many numbers a numeric kind holds, what separates them, whether whole. */
typedef struct Shape {
  int count;
  char sep;
  int whole;
} Shape;

static const Shape shapes[] = {
  [LC_CLI_INT] = {1, '\0', 1},
  [LC_CLI_U32] = {1, '\0', 1},
  [LC_CLI_DOUBLE] = {1, '\0', 0},
  [LC_CLI_TRIPLE] = {3, ',', 0},
  [LC_CLI_DIMS] = {3, ',', 1},
  [LC_CLI_SIZE] = {2, 'x', 1},
  [LC_CLI_PAIR] = {2, ',', 0},
  [LC_CLI_QUAD] = {4, ',', 0},
};

/* One number at s, whole or not, finite and in o's range; *end is where it
   stops. strtod and strtoll would skip leading blanks and take "inf" or hex
   ("0x10"): a value starts with a digit, a sign or a point, and is decimal.
   Whole numbers are range-checked as long long before any narrowing, so
   "4294967297" is out of range for a uint32_t row rather than 1. */
static int parse_number(const char *s, int whole, const lc_CliOption *o, double *out, const char **end)
{
  char *stop;
  const char *digits = s + (*s == '-' || *s == '+');
  if (!isdigit((unsigned char)*digits) && (whole || *digits != '.')) return -1;
  if (digits[0] == '0' && (digits[1] == 'x' || digits[1] == 'X') && !whole) return -1;
  errno = 0;
  double v = whole ? (double)strtoll(s, &stop, 10) : strtod(s, &stop);
  if (errno || !isfinite(v) || v < o->lo || v > o->hi || (o->hi_open && v >= o->hi)) return -1;
  *out = v;
  *end = stop;
  return 0;
}

/* The shape's numbers at s, nothing after them; 0 or -1. */
static int parse_numbers(const char *s, const Shape *shape, const lc_CliOption *o, double out[4])
{
  for (int n = 0; n < shape->count; n++) {
    const char *end;
    if (parse_number(s, shape->whole, o, &out[n], &end) != 0) return -1;
    char want = n + 1 < shape->count ? shape->sep : '\0';
    if (*end != want) return -1;
    s = end + 1;
  }
  return 0;
}

static int parse_u64(const char *s, uint64_t *out)
{
  char *end;
  if (!isdigit((unsigned char)*s)) return -1;
  errno = 0;
  unsigned long long v = strtoull(s, &end, 10);
  if (errno || *end) return -1;
  *out = v;
  return 0;
}

/* Stores the numbers of a numeric kind in its type. */
static void store_numbers(lc_CliKind kind, const double *v, int count, void *dest)
{
  for (int n = 0; n < count; n++) {
    if (kind == LC_CLI_INT) ((int *)dest)[n] = (int)v[n];
    else if (kind == LC_CLI_DOUBLE || kind == LC_CLI_TRIPLE || kind == LC_CLI_PAIR || kind == LC_CLI_QUAD)
      ((double *)dest)[n] = v[n];
    else ((uint32_t *)dest)[n] = (uint32_t)v[n];
  }
}

/* Parses value for o into dest; 0, or -1 leaving dest as it was. */
static int store(const lc_CliOption *o, const char *value, void *dest)
{
  double v[4];
  int choice;
  switch (o->kind) {
  case LC_CLI_FLAG: *(int *)dest = 1; return 0;
  case LC_CLI_STRING: *(const char **)dest = value; return 0;
  case LC_CLI_U64: return parse_u64(value, dest);
  case LC_CLI_ENUM:
    if (o->parse(value, &choice) != 0) return -1;
    *(int *)dest = choice;
    return 0;
  default:
    if (parse_numbers(value, &shapes[o->kind], o, v) != 0) return -1;
    store_numbers(o->kind, v, shapes[o->kind].count, dest);
    return 0;
  }
}

/* A bound as the user would type it: whole numbers in full ("1048576", not
   "1.04858e+06", which reads as a different number), others shortest. */
static void format_bound(double v, char *buf, size_t size)
{
  if (v == floor(v) && fabs(v) < 1e15) snprintf(buf, size, "%.0f", v);
  else snprintf(buf, size, "%g", v);
}

/* "in 1..8192", "> 0", "in (0, 180)", ...: the range of a numeric row, for messages. */
static void describe_range(const lc_CliOption *o, char *buf, size_t size)
{
  int low = o->lo > -LC_CLI_UNBOUNDED, high = o->hi < LC_CLI_UNBOUNDED;
  char lo[32], hi[32];
  format_bound(o->lo, lo, sizeof lo);
  format_bound(o->hi, hi, sizeof hi);
  char close = o->hi_open ? ')' : ']';
  if (o->lo == LC_CLI_POSITIVE && !high) snprintf(buf, size, " > 0");
  else if (o->lo == LC_CLI_POSITIVE) snprintf(buf, size, " in (0, %s%c", hi, close);
  else if (low && high && o->hi_open) snprintf(buf, size, " in [%s, %s)", lo, hi);
  else if (low && high) snprintf(buf, size, " in %s..%s", lo, hi);
  else if (low) snprintf(buf, size, " >= %s", lo);
  else if (high) snprintf(buf, size, " %s %s", o->hi_open ? "<" : "<=", hi);
  else buf[0] = '\0';
}

/* What a row's value must look like, for the message about a bad one. */
static void describe_value(const lc_CliOption *o, char *buf, size_t size)
{
  char range[96]; /* two bounds of up to 31 characters each and the words around them */
  describe_range(o, range, sizeof range);
  switch (o->kind) {
  case LC_CLI_U64: snprintf(buf, size, "a whole number >= 0"); break;
  case LC_CLI_ENUM: snprintf(buf, size, "one of %s", o->value); break;
  case LC_CLI_INT:
  case LC_CLI_U32: snprintf(buf, size, "a whole number%s", range); break;
  case LC_CLI_DOUBLE: snprintf(buf, size, "a number%s", range); break;
  default:
    snprintf(buf, size, "%s, %s%s", o->value, shapes[o->kind].whole ? "whole numbers" : "numbers", range);
    break;
  }
}

/* ---- parsing ---- */

static int find_option(const lc_CliCommand *cmd, const char *name)
{
  for (int k = 0; cmd->options[k].name; k++)
    if (strcmp(cmd->options[k].name, name) == 0) return k;
  return -1;
}

int lc_cli_given(const lc_CliCommand *cmd, const lc_CliParsed *p, const char *name)
{
  int k = find_option(cmd, name);
  assert(k >= 0);
  return p->given[k];
}

/* "-" alone is an operand (a file called "-"), as is everything not starting with "-". */
static int is_option(const char *word) { return word[0] == '-' && word[1] != '\0'; }

/* Reads the option at argv[*i] (and its value, advancing *i); LC_CLI_PROCEED or an exit status. */
static int parse_option(const lc_CliCommand *cmd, int argc, char **argv, int *i, void *args, lc_CliParsed *out)
{
  const char *name = argv[*i];
  int k = find_option(cmd, name);
  if (k < 0) return lc_cli_usage_error(cmd->name, "unknown option %s", name);
  const lc_CliOption *o = &cmd->options[k];
  const char *value = NULL;
  const char *next = *i + 1 < argc ? argv[*i + 1] : "";
  int omitted = o->optional_value && !isdigit((unsigned char)next[0]) && next[0] != '.';
  if (o->kind != LC_CLI_FLAG && !omitted) {
    if (*i + 1 >= argc) return lc_cli_usage_error(cmd->name, "%s needs a value (%s)", name, o->value);
    value = argv[++*i];
  }
  if (!omitted && store(o, value, (char *)args + o->offset) != 0) {
    char want[160];
    describe_value(o, want, sizeof want);
    return lc_cli_usage_error(cmd->name, "bad value for %s: %s (%s)", name, value, want);
  }
  assert(k < LC_CLI_MAX_OPTIONS);
  out->given[k] = *i + 1;
  return LC_CLI_PROCEED;
}

/* After the words: enough operands and every required option. */
static int check_complete(const lc_CliCommand *cmd, const lc_CliParsed *p)
{
  if (p->noperands < cmd->min_operands) return lc_cli_usage_error(cmd->name, "needs %s", cmd->operands);
  for (int k = 0; cmd->options[k].name; k++)
    if (cmd->options[k].required && !p->given[k])
      return lc_cli_usage_error(cmd->name, "needs %s %s", cmd->options[k].name, cmd->options[k].value);
  return LC_CLI_PROCEED;
}

int lc_cli_parse(const lc_CliCommand *cmd, int argc, char **argv, void *args, lc_CliParsed *out)
{
  memset(out, 0, sizeof *out);
  for (int i = 0; i < argc; i++) {
    const char *word = argv[i];
    if (strcmp(word, "--help") == 0 || strcmp(word, "-h") == 0) {
      lc_cli_print_usage(stdout, cmd, 1);
      return 0;
    }
    if (is_option(word)) {
      int status = parse_option(cmd, argc, argv, &i, args, out);
      if (status != LC_CLI_PROCEED) return status;
    } else if (out->noperands < cmd->max_operands) {
      out->operands[out->noperands++] = word;
    } else {
      return lc_cli_usage_error(cmd->name, "unexpected argument %s (takes %s)", word,
                                cmd->max_operands ? cmd->operands : "no operands");
    }
  }
  return check_complete(cmd, out);
}

/* ---- usage ---- */

/* Prints word on the current line when it fits, else on a new indented one;
   returns the new column. */
static int put_word(FILE *out, const char *word, int column)
{
  int len = (int)strlen(word);
  if (column + 1 + len > USAGE_COLUMNS) {
    fputs("\n       ", out);
    column = 7;
  } else {
    fputc(' ', out);
    column++;
  }
  fputs(word, out);
  return column + len;
}

/* "--size WxH", "[--size WxH]" or "[--quiet]": how the synopsis shows a row. */
static void option_synopsis(const lc_CliOption *o, char *buf, size_t size)
{
  const char *open = o->required ? "" : "[", *close = o->required ? "" : "]";
  if (o->value && o->optional_value) snprintf(buf, size, "%s%s [%s]%s", open, o->name, o->value, close);
  else if (o->value) snprintf(buf, size, "%s%s %s%s", open, o->name, o->value, close);
  else snprintf(buf, size, "%s%s%s", open, o->name, close);
}

/* "PREFIX NAME OPERANDS REQUIRED-OPTIONS [OPTIONS...]", wrapped. */
static void print_synopsis(FILE *out, const char *prefix, const lc_CliCommand *cmd)
{
  char word[160];
  int column = fprintf(out, "%s%s", prefix, cmd->name);
  if (cmd->operands && *cmd->operands) column = put_word(out, cmd->operands, column);
  for (int pass = 0; pass < 2; pass++) /* required options first, as in "FILE.lcv -o OUT.png [...]" */
    for (const lc_CliOption *o = cmd->options; o->name; o++) {
      if (o->required != !pass) continue;
      option_synopsis(o, word, sizeof word);
      column = put_word(out, word, column);
    }
  fputc('\n', out);
}

void lc_cli_print_usage(FILE *out, const lc_CliCommand *cmd, int detailed)
{
  if (!detailed) {
    print_synopsis(out, "  ", cmd);
    return;
  }
  print_synopsis(out, "usage: lodcast ", cmd);
  fprintf(out, "%s\n", cmd->summary);
  char word[LC_CLI_MAX_OPTIONS][160];
  int n = 0, width = 0;
  for (const lc_CliOption *o = cmd->options; o->name; o++, n++) {
    int len = snprintf(word[n], sizeof word[n], "%s%s%s%s%s", o->name, o->value ? " " : "",
                       o->optional_value ? "[" : "", o->value ? o->value : "", o->optional_value ? "]" : "");
    if (len > width && len <= 24) width = len; /* longer ones push their help right */
  }
  for (int k = 0; k < n; k++) fprintf(out, "  %-*s  %s\n", width, word[k], cmd->options[k].help);
  if (cmd->notes) fputs(cmd->notes, out);
}

int lc_cli_quiet(void)
{
  const char *q = getenv("LODCAST_QUIET");
  return q && *q && strcmp(q, "0") != 0;
}
