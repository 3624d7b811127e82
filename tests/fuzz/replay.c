/* The regression driver: runs every file of a target's corpus through its
   LLVMFuzzerTestOneInput without libFuzzer (any compiler, any build: the
   plain suite and `make asan` run it), one child process per input, which
   must exit normally within REPLAY_SECONDS. Prints "N passed, N failed" as
   tests/run.sh expects, and a FAIL line per input that crashed or hung. The
   binary is test_fuzz_TARGET; the corpus is argv[1], else
   $LODCAST_DATA/tests/fuzz/corpus/TARGET, else that path from the working
   folder. An empty or missing corpus is a failure. */
#include <dirent.h>
#include <signal.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
#include <sys/wait.h>
#include <unistd.h>

#define REPLAY_SECONDS 60
#define REPLAY_MAX_BYTES (16u << 20)

static const char *target = "?"; /* for messages: the part of the binary's name after test_fuzz_ */

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size);

/* The file's bytes (malloc'ed, *n of them), or NULL. */
static uint8_t *read_file(const char *path, size_t *n)
{
  FILE *f = fopen(path, "rb");
  if (!f) return NULL;
  uint8_t *buf = malloc(REPLAY_MAX_BYTES);
  *n = buf ? fread(buf, 1, REPLAY_MAX_BYTES, f) : 0;
  int bad = !buf || ferror(f) || !feof(f);
  fclose(f);
  if (bad) {
    free(buf);
    return NULL;
  }
  return buf;
}

/* Runs one input in a child: 0 when it exited with status 0, else -1 with
   the reason printed. */
static int replay(const char *path, const char *name)
{
  fflush(NULL);
  pid_t pid = fork();
  if (pid < 0) {
    perror("fork");
    return -1;
  }
  if (pid == 0) {
    size_t n;
    uint8_t *data = read_file(path, &n);
    if (!data) {
      fprintf(stderr, "%s: cannot read\n", path);
      _exit(3);
    }
    /* Results of the code under test (prep's summary line) are not ours to print. */
    if (!freopen("/dev/null", "w", stdout)) _exit(3);
    alarm(REPLAY_SECONDS);
    LLVMFuzzerTestOneInput(data, n);
    free(data);
    exit(0);
  }
  int status;
  if (waitpid(pid, &status, 0) != pid) return -1;
  if (WIFEXITED(status) && WEXITSTATUS(status) == 0) return 0;
  if (WIFSIGNALED(status))
    fprintf(stderr, "FAIL %s/%s: %s\n", target, name,
            WTERMSIG(status) == SIGALRM ? "ran past the time limit" : strsignal(WTERMSIG(status)));
  else fprintf(stderr, "FAIL %s/%s: exit status %d\n", target, name, WEXITSTATUS(status));
  return -1;
}

static int is_file(const char *dir, const char *name, char *path, size_t cap)
{
  struct stat st;
  snprintf(path, cap, "%s/%s", dir, name);
  return name[0] != '.' && stat(path, &st) == 0 && S_ISREG(st.st_mode);
}

int main(int argc, char **argv)
{
  const char *base = strrchr(argv[0], '/');
  base = base ? base + 1 : argv[0];
  if (strncmp(base, "test_fuzz_", 10) == 0) target = base + 10;
  char dir[4096];
  const char *root = getenv("LODCAST_DATA");
  if (argc > 1) snprintf(dir, sizeof dir, "%s", argv[1]);
  else snprintf(dir, sizeof dir, "%s%stests/fuzz/corpus/%s", root && *root ? root : "", root && *root ? "/" : "",
                target);
  struct dirent **names = NULL;
  int count = scandir(dir, &names, NULL, alphasort);
  int passed = 0, failed = 0;
  if (count < 0) {
    fprintf(stderr, "FAIL %s: no corpus at %s\n", target, dir);
    failed++;
    count = 0;
  }
  char path[8192];
  for (int i = 0; i < count; i++) {
    if (is_file(dir, names[i]->d_name, path, sizeof path)) {
      if (replay(path, names[i]->d_name) == 0) passed++;
      else failed++;
    }
    free(names[i]);
  }
  free(names);
  if (passed + failed == 0) {
    fprintf(stderr, "FAIL %s: the corpus at %s is empty\n", target, dir);
    failed++;
  }
  printf("%d passed, %d failed\n", passed, failed);
  return failed ? 1 : 0;
}
