/* The command line's option parser: every kind stores what it should and
   rejects garbage with one message and exit status 2, leaving its field alone;
   operands, required options, --help, positions of use, and usage printing. */
#include <stdint.h>
#include <string.h>
#include <unistd.h>

#include "check.h"
#include "cli_options.h"

typedef struct Args {
  const char *out;
  int flag, i, colour;
  uint32_t u, dims[3], size[2], count;
  uint64_t big;
  double real, vec[3], angle, pair[2], quad[4];
} Args;

static int parse_colour(const char *word, int *out)
{
  if (strcmp(word, "red") == 0) *out = 1;
  else if (strcmp(word, "blue") == 0) *out = 2;
  else return -1;
  return 0;
}

static const lc_CliOption options[] = {
  {.name = "-o", .kind = LC_CLI_STRING, .offset = offsetof(Args, out), .value = "OUT", .help = "output",
   .required = 1},
  {.name = "--flag", .kind = LC_CLI_FLAG, .offset = offsetof(Args, flag), .help = "a flag"},
  {.name = "--int", .kind = LC_CLI_INT, .offset = offsetof(Args, i), .value = "N", .help = "an int", .lo = -5, .hi = 5},
  {.name = "--u32", .kind = LC_CLI_U32, .offset = offsetof(Args, u), .value = "N", .help = "a u32", .lo = 1, .hi = 10},
  {.name = "--big", .kind = LC_CLI_U64, .offset = offsetof(Args, big), .value = "N", .help = "a u64"},
  {.name = "--real", .kind = LC_CLI_DOUBLE, .offset = offsetof(Args, real), .value = "X", .help = "a positive number",
   .lo = LC_CLI_POSITIVE, .hi = LC_CLI_UNBOUNDED},
  {.name = "--vec", .kind = LC_CLI_TRIPLE, .offset = offsetof(Args, vec), .value = "x,y,z", .help = "a vector",
   .lo = -1, .hi = 1},
  {.name = "--dims", .kind = LC_CLI_DIMS, .offset = offsetof(Args, dims), .value = "X,Y,Z", .help = "dims", .lo = 1,
   .hi = 100},
  {.name = "--size", .kind = LC_CLI_SIZE, .offset = offsetof(Args, size), .value = "WxH", .help = "a size", .lo = 1,
   .hi = 64},
  {.name = "--angle", .kind = LC_CLI_DOUBLE, .offset = offsetof(Args, angle), .value = "DEG", .help = "an angle",
   .lo = LC_CLI_POSITIVE, .hi = 180, .hi_open = 1},
  {.name = "--count", .kind = LC_CLI_U32, .offset = offsetof(Args, count), .value = "N", .help = "a count", .lo = 0,
   .hi = UINT32_MAX},
  {.name = "--colour", .kind = LC_CLI_ENUM, .offset = offsetof(Args, colour), .value = "red|blue", .help = "a colour",
   .parse = parse_colour},
  {.name = "--pair", .kind = LC_CLI_PAIR, .offset = offsetof(Args, pair), .value = "a,b", .help = "a pair", .lo = 0,
   .hi = 10},
  {.name = "--quad", .kind = LC_CLI_QUAD, .offset = offsetof(Args, quad), .value = "a,b,c,d", .help = "four numbers",
   .lo = 0, .hi = 128, .optional_value = 1},
  {NULL},
};

static int run_nothing(int argc, char **argv)
{
  (void)argc;
  (void)argv;
  return 0;
}

static const lc_CliCommand cmd = {
  .name = "test", .operands = "A [B]", .min_operands = 1, .max_operands = 2, .summary = "A test command.",
  .options = options, .notes = "Notes.\n", .run = run_nothing,
};

static char captured_err[4096], captured_out[4096];

/* Reads what fd received into buf while it pointed at f. */
static void read_back(FILE *f, char *buf, size_t size)
{
  rewind(f);
  size_t n = fread(buf, 1, size - 1, f);
  buf[n] = '\0';
  fclose(f);
}

/* lc_cli_parse on the words (NULL-terminated) into a fresh Args with *a's
   defaults, its stderr and stdout captured. */
static int parse(Args *a, lc_CliParsed *p, const char *const *words)
{
  char *argv[32];
  int argc = 0;
  while (words[argc]) {
    argv[argc] = (char *)words[argc];
    argc++;
  }
  FILE *err = tmpfile(), *out = tmpfile();
  fflush(stdout);
  int saved_err = dup(2), saved_out = dup(1);
  dup2(fileno(err), 2);
  dup2(fileno(out), 1);
  int status = lc_cli_parse(&cmd, argc, argv, a, p);
  fflush(stdout);
  dup2(saved_err, 2);
  dup2(saved_out, 1);
  close(saved_err);
  close(saved_out);
  read_back(err, captured_err, sizeof captured_err);
  read_back(out, captured_out, sizeof captured_out);
  return status;
}

static int one_line(const char *s)
{
  const char *nl = strchr(s, '\n');
  return nl && nl[1] == '\0';
}

static void test_every_kind_stores(void)
{
  Args a = {0};
  lc_CliParsed p;
  const char *words[] = {"in", "-o", "x.png", "--flag", "--int", "-5", "--u32", "10", "--big",
                         "18446744073709551615", "--real", "1e-300", "--vec", "-1,0.5,1", "--dims", "1,2,100",
                         "--size", "64x3", "--colour", "blue", "--angle", "179.5", "--count", "4294967295", "-",
                         NULL};
  int status = parse(&a, &p, words);
  CHECK(status == LC_CLI_PROCEED, "a full parse proceeds: %d, %s", status, captured_err);
  CHECK(captured_err[0] == '\0' && captured_out[0] == '\0', "nothing printed: %s", captured_err);
  CHECK(a.out && strcmp(a.out, "x.png") == 0 && a.flag == 1 && a.i == -5 && a.u == 10, "strings, flags, ints");
  CHECK(a.big == UINT64_MAX && a.real == 1e-300, "u64 and double");
  CHECK(a.vec[0] == -1 && a.vec[1] == 0.5 && a.vec[2] == 1, "triple");
  CHECK(a.dims[0] == 1 && a.dims[1] == 2 && a.dims[2] == 100 && a.size[0] == 64 && a.size[1] == 3, "dims, size");
  CHECK(a.colour == 2, "enum");
  CHECK(a.angle == 179.5 && a.count == UINT32_MAX, "below an open bound; a u32's whole range");
  CHECK(p.noperands == 2 && strcmp(p.operands[0], "in") == 0 && strcmp(p.operands[1], "-") == 0,
        "operands, \"-\" among them");
  CHECK(lc_cli_given(&cmd, &p, "--flag") > 0 && lc_cli_given(&cmd, &p, "--colour") > lc_cli_given(&cmd, &p, "--int"),
        "positions of use: later is larger");
  Args b = {0};
  const char *twice[] = {"in", "-o", "a", "--int", "1", "-o", "b", NULL};
  CHECK(parse(&b, &p, twice) == LC_CLI_PROCEED && strcmp(b.out, "b") == 0 && lc_cli_given(&cmd, &p, "--real") == 0,
        "the last use wins; an absent option is 0");
}

/* A pair, four numbers, and a value that may be left out: then the next word
   is an operand or an option unless it starts with a digit or a point, and
   the field keeps its default; a word that does is the value and must parse. */
static void test_pair_quad_optional(void)
{
  lc_CliParsed p;
  Args a = {.quad = {1, 2, 3, 4}};
  const char *full[] = {"in", "-o", "x", "--pair", "0.5,10", "--quad", "0.1,0.7,0.2,10", NULL};
  CHECK(parse(&a, &p, full) == LC_CLI_PROCEED && a.pair[0] == 0.5 && a.pair[1] == 10 && a.quad[0] == 0.1 &&
        a.quad[1] == 0.7 && a.quad[2] == 0.2 && a.quad[3] == 10, "pair and quad: %s", captured_err);
  Args b = {.quad = {1, 2, 3, 4}};
  const char *bare[] = {"-o", "x", "--quad", "in.lcv", "--quad", NULL};
  CHECK(parse(&b, &p, bare) == LC_CLI_PROCEED && lc_cli_given(&cmd, &p, "--quad") > 0 && p.noperands == 1 &&
        strcmp(p.operands[0], "in.lcv") == 0 && b.quad[0] == 1 && b.quad[3] == 4,
        "--quad without a value, before an operand and last: %s", captured_err);
  Args c = {.quad = {1, 2, 3, 4}};
  const char *before_option[] = {"in", "--quad", "-o", "x", NULL};
  CHECK(parse(&c, &p, before_option) == LC_CLI_PROCEED && c.quad[2] == 3 && strcmp(c.out, "x") == 0,
        "--quad before an option: %s", captured_err);
  const char *short_quad[] = {"in", "-o", "x", "--quad", "0.1,0.7", NULL};
  CHECK(parse(&c, &p, short_quad) == 2 && strstr(captured_err, "bad value for --quad: 0.1,0.7 (a,b,c,d, numbers in 0..128)"),
        "a quad of two: %s", captured_err);
  const char *far_pair[] = {"in", "-o", "x", "--pair", "1,11", NULL};
  CHECK(parse(&c, &p, far_pair) == 2 && strstr(captured_err, "--pair"), "a pair out of range: %s", captured_err);
  FILE *f = tmpfile();
  lc_cli_print_usage(f, &cmd, 1);
  char usage[4096];
  read_back(f, usage, sizeof usage);
  CHECK(strstr(usage, "[--quad [a,b,c,d]]") && strstr(usage, "\n  --quad [a,b,c,d] ") && strstr(usage, "four numbers"),
        "usage shows the optional value: %s", usage);
}

static int same_values(const Args *a, const Args *b)
{
  return a->i == b->i && a->u == b->u && a->big == b->big && a->real == b->real && a->colour == b->colour &&
         a->angle == b->angle && a->count == b->count &&
         memcmp(a->vec, b->vec, sizeof a->vec) == 0 && memcmp(a->dims, b->dims, sizeof a->dims) == 0 &&
         memcmp(a->size, b->size, sizeof a->size) == 0;
}

/* Each bad word for its option: status 2, one line naming the option, field untouched. */
static void test_bad_values(void)
{
  static const char *const bad[][2] = {
    {"--int", "6"},        {"--int", "1.5"},       {"--int", "abc"},    {"--int", " 3"},       {"--int", ""},
    {"--u32", "0"},        {"--u32", "-1"},        {"--u32", "11"},     {"--big", "-1"},       {"--big", "1x"},
    {"--big", "18446744073709551616"},             {"--real", "0"},     {"--real", "-1"},      {"--real", "inf"},
    {"--real", "nan"},     {"--real", "1e999"},    {"--real", "2,3"},   {"--vec", "1,0"},      {"--vec", "0,0,0,0"},
    {"--vec", "2,0,0"},    {"--vec", "0,,0"},      {"--dims", "1,1"},   {"--dims", "1,1.5,1"}, {"--dims", "0,1,1"},
    {"--size", "10"},      {"--size", "10x0"},     {"--size", "10x10x"}, {"--size", "65x1"},   {"--colour", "green"},
    /* too large for the type: out of range, not wrapped (2^32 + 1 would be 1, 2^32 + 10 would be 10) */
    {"--size", "4294967297x1"}, {"--size", "1x4294967297"}, {"--size", "18446744073709551617x1"},
    {"--u32", "4294967297"}, {"--u32", "4294967306"}, {"--count", "4294967296"}, {"--int", "4294967296"},
    {"--int", "-4294967296"}, {"--int", "9223372036854775808"}, {"--dims", "4294967297,1,1"},
    /* hex is not a decimal number (strtod would take it) */
    {"--real", "0x10"}, {"--real", "-0X1p3"}, {"--vec", "0x1,0,0"}, {"--angle", "0x10"},
    /* an open bound: hi itself is out */
    {"--angle", "180"}, {"--angle", "0"}, {"--angle", "180.0000001"},
  };
  for (size_t k = 0; k < sizeof bad / sizeof bad[0]; k++) {
    Args a = {.i = 4, .u = 7, .big = 9, .real = 3, .vec = {9, 9, 9}, .dims = {7, 7, 7}, .size = {5, 5}, .colour = 1,
              .angle = 30, .count = 3};
    Args before = a;
    lc_CliParsed p;
    const char *words[] = {"in", "-o", "x", bad[k][0], bad[k][1], NULL};
    int status = parse(&a, &p, words);
    CHECK(status == 2, "%s '%s' is bad usage: %d", bad[k][0], bad[k][1], status);
    CHECK(one_line(captured_err) && strncmp(captured_err, "lodcast: test: bad value for ", 29) == 0 &&
              strstr(captured_err, bad[k][0]),
          "one line naming %s: %s", bad[k][0], captured_err);
    CHECK(same_values(&a, &before), "%s '%s' leaves the fields alone", bad[k][0], bad[k][1]);
  }
}

/* The message for a bad value states the row's range as it is checked, whole
   bounds in full ("1..4294967295", not "4.29497e+09"). */
static void test_range_messages(void)
{
  static const char *const cases[][3] = {
    {"--angle", "180", "(a number in (0, 180))"},
    {"--count", "4294967296", "(a whole number in 0..4294967295)"},
    {"--u32", "4294967297", "(a whole number in 1..10)"},
    {"--int", "6", "(a whole number in -5..5)"},
    {"--size", "4294967297x1", "(WxH, whole numbers in 1..64)"},
    {"--real", "0x10", "(a number > 0)"},
    {"--vec", "2,0,0", "(x,y,z, numbers in -1..1)"},
  };
  for (size_t k = 0; k < sizeof cases / sizeof cases[0]; k++) {
    Args a = {0};
    lc_CliParsed p;
    int status = parse(&a, &p, (const char *[]){"in", "-o", "x", cases[k][0], cases[k][1], NULL});
    CHECK(status == 2 && one_line(captured_err) && strstr(captured_err, cases[k][2]), "%s %s says %s: %s",
          cases[k][0], cases[k][1], cases[k][2], captured_err);
  }
}

static void expect_usage_error(const char *const *words, const char *text, const char *what)
{
  Args a = {0};
  lc_CliParsed p;
  int status = parse(&a, &p, words);
  CHECK(status == 2 && one_line(captured_err) && strstr(captured_err, text) &&
            strstr(captured_err, "(see 'lodcast help test')"),
        "%s: status %d, %s", what, status, captured_err);
}

static void test_usage_errors(void)
{
  expect_usage_error((const char *[]){"in", "-o", "x", "--nope", NULL}, "lodcast: test: unknown option --nope",
                     "unknown option");
  expect_usage_error((const char *[]){"in", "-o", "x", "--int", NULL}, "--int needs a value", "missing value");
  expect_usage_error((const char *[]){"-o", "x", NULL}, "needs A [B]", "missing operand");
  expect_usage_error((const char *[]){"a", "b", "c", "-o", "x", NULL}, "unexpected argument c", "extra operand");
  expect_usage_error((const char *[]){"a", "--flag", NULL}, "needs -o OUT", "required option");
}

static void test_help_and_usage(void)
{
  Args a = {0};
  lc_CliParsed p;
  int status = parse(&a, &p, (const char *[]){"in", "--nope", "--help", NULL});
  CHECK(status == 2 && captured_out[0] == '\0', "an unknown option before --help is still an error");
  status = parse(&a, &p, (const char *[]){"in", "--help", "--nope", NULL});
  CHECK(status == 0 && captured_err[0] == '\0' && strstr(captured_out, "usage: lodcast test A [B] -o OUT [--flag]") &&
            strstr(captured_out, "--colour red|blue") && strstr(captured_out, "a positive number") &&
            strstr(captured_out, "Notes."),
        "--help prints the detailed usage on stdout and stops: %s", captured_out);
  char *text = NULL;
  size_t size = 0;
  FILE *f = open_memstream(&text, &size);
  lc_cli_print_usage(f, &cmd, 0);
  fclose(f);
  CHECK(strncmp(text, "  test A [B] -o OUT [--flag] [--int N]", 38) == 0 && !strstr(text, "a colour"),
        "the synopsis puts required options first and no help: %s", text);
  for (const char *line = text; *line; line = strchr(line, '\n') + 1)
    CHECK(strchr(line, '\n') - line <= 100, "synopsis lines wrap at 100 columns: %s", line);
  free(text);
}

static void test_messages(void)
{
  FILE *err = tmpfile();
  int saved = dup(2);
  dup2(fileno(err), 2);
  int failure = lc_cli_failure("test", "cannot open %s", "x.lcv");
  int usage = lc_cli_usage_error(NULL, "no command");
  dup2(saved, 2);
  close(saved);
  read_back(err, captured_err, sizeof captured_err);
  CHECK(failure == 1 && usage == 2, "failures are 1, usage errors 2");
  CHECK(strcmp(captured_err, "lodcast: test: cannot open x.lcv\nlodcast: no command (see 'lodcast help')\n") == 0,
        "one line each: %s", captured_err);
}

int main(void)
{
  test_every_kind_stores();
  test_pair_quad_optional();
  test_bad_values();
  test_range_messages();
  test_usage_errors();
  test_help_and_usage();
  test_messages();
  return check_summary();
}
