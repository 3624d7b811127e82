#include "video.h"

#include <errno.h>
#include <fcntl.h>
#include <math.h>
#include <signal.h>
#include <spawn.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <strings.h>
#include <sys/wait.h>
#include <time.h>
#include <unistd.h>

#include "atomic_file.h"

extern char **environ;

struct lc_Video {
  lc_AtomicFile *af;
  char *path;         /* the destination, for messages */
  char *ffmpeg;
  const char *format; /* ffmpeg's name of the container */
  double fps;
  int crf;
  pid_t pid;          /* 0 until the first frame starts ffmpeg */
  int pipe;           /* the write end of ffmpeg's stdin, -1 when closed */
  FILE *log;          /* ffmpeg's stderr, an unlinked temporary file */
  uint32_t width, height;
  uint64_t frames;
  int failed;         /* ffmpeg stopped taking frames: only finish or abort are left */
  char failure[512];  /* why, said again by every later call */
};

/* The container for path's extension, or NULL. */
static const char *container_of(const char *path)
{
  static const struct { const char *ext, *format; } known[] = {{".mp4", "mp4"}, {".mov", "mov"}, {".mkv", "matroska"}};
  size_t len = strlen(path);
  for (size_t i = 0; i < sizeof known / sizeof known[0]; i++) {
    size_t n = strlen(known[i].ext);
    if (len > n && strcasecmp(path + len - n, known[i].ext) == 0) return known[i].format;
  }
  return NULL;
}

static char *copy_string(const char *s)
{
  char *c = malloc(strlen(s) + 1);
  return c ? strcpy(c, s) : NULL;
}

int lc_video_open(const char *path, const lc_VideoOptions *opt, lc_Video **out, lc_Err *err)
{
  *out = NULL;
  const char *format = container_of(path);
  if (!format) return lc_fail(err, LC_E_USAGE, "video %s: the name must end in .mp4, .mov or .mkv", path);
  if (!opt->ffmpeg || !*opt->ffmpeg) return lc_fail(err, LC_E_USAGE, "video %s: no ffmpeg program given", path);
  if (!(opt->fps > 0 && opt->fps <= 1000))
    return lc_fail(err, LC_E_USAGE, "video %s: fps must be in (0, 1000], got %g", path, opt->fps);
  if (opt->crf < 0 || opt->crf > 51)
    return lc_fail(err, LC_E_USAGE, "video %s: crf must be 0..51, got %d", path, opt->crf);
  lc_Video *v = calloc(1, sizeof *v);
  if (!v || !(v->path = copy_string(path)) || !(v->ffmpeg = copy_string(opt->ffmpeg))) {
    lc_video_abort(v);
    return lc_fail(err, LC_E_NOMEM, "out of memory opening video %s", path);
  }
  v->pipe = -1;
  v->format = format;
  v->fps = opt->fps;
  v->crf = opt->crf;
  int rc = lc_atomic_open(path, &v->af, err);
  if (rc != LC_OK) {
    lc_video_abort(v);
    return rc;
  }
  *out = v;
  return LC_OK;
}

/* ffmpeg's last line of output (its error), into buf. */
static const char *last_log_line(FILE *log, char *buf, size_t size)
{
  buf[0] = '\0';
  if (!log || fflush(log) != 0 || fseek(log, 0, SEEK_END) != 0) return buf;
  long end = ftell(log), start = end > (long)size - 1 ? end - ((long)size - 1) : 0;
  if (end <= 0 || fseek(log, start, SEEK_SET) != 0) return buf;
  size_t n = fread(buf, 1, size - 1, log);
  buf[n] = '\0';
  while (n > 0 && (buf[n - 1] == '\n' || buf[n - 1] == '\r' || buf[n - 1] == ' ')) buf[--n] = '\0';
  char *line = strrchr(buf, '\n');
  return line ? line + 1 : buf;
}

/* Starts ffmpeg for frames of w x h: raw RGBA on its stdin, its stderr into
   v->log, the file written at the temporary path. */
static int start_ffmpeg(lc_Video *v, uint32_t w, uint32_t h, lc_Err *err)
{
  char size[32], rate[32], crf[8], output[4200];
  snprintf(size, sizeof size, "%ux%u", w, h);
  snprintf(rate, sizeof rate, "%.9g", v->fps);
  snprintf(crf, sizeof crf, "%d", v->crf);
  /* "file:" so that a name with a colon is never read as a protocol */
  if ((size_t)snprintf(output, sizeof output, "file:%s", lc_atomic_temp_path(v->af)) >= sizeof output)
    return lc_fail(err, LC_E_USAGE, "video %s: the path is too long", v->path);
  int pad = (w | h) & 1;
  const char *argv[40];
  int n = 0;
  const char *head[] = {v->ffmpeg, "-hide_banner", "-loglevel", "error", "-f", "rawvideo", "-pix_fmt", "rgba",
                        "-video_size", size, "-framerate", rate, "-i", "pipe:0"};
  for (size_t i = 0; i < sizeof head / sizeof head[0]; i++) argv[n++] = head[i];
  if (pad) argv[n++] = "-vf", argv[n++] = "pad=ceil(iw/2)*2:ceil(ih/2)*2";
  const char *tail[] = {"-c:v", "libx264", "-crf", crf, "-pix_fmt", "yuv420p", "-f", v->format};
  for (size_t i = 0; i < sizeof tail / sizeof tail[0]; i++) argv[n++] = tail[i];
  /* the index at the front: a browser starts playing before the whole file is in */
  if (strcmp(v->format, "matroska") != 0) argv[n++] = "-movflags", argv[n++] = "+faststart";
  argv[n++] = "-y"; /* the temporary file exists already: ours, made with O_EXCL */
  argv[n++] = output;
  argv[n] = NULL;

  int fds[2];
  if (!(v->log = tmpfile()))
    return lc_fail(err, LC_E_IO, "video %s: cannot create a file for ffmpeg's messages: %s", v->path, strerror(errno));
  if (pipe(fds) != 0) return lc_fail(err, LC_E_IO, "video %s: cannot make a pipe: %s", v->path, strerror(errno));
  /* ffmpeg gets the read end as its stdin only; no other child keeps the write end open */
  fcntl(fds[0], F_SETFD, FD_CLOEXEC);
  fcntl(fds[1], F_SETFD, FD_CLOEXEC);
  posix_spawn_file_actions_t fa;
  int rc = posix_spawn_file_actions_init(&fa);
  if (rc == 0) {
    posix_spawn_file_actions_adddup2(&fa, fds[0], STDIN_FILENO);
    posix_spawn_file_actions_addopen(&fa, STDOUT_FILENO, "/dev/null", O_WRONLY, 0);
    posix_spawn_file_actions_adddup2(&fa, fileno(v->log), STDERR_FILENO);
    rc = posix_spawn(&v->pid, v->ffmpeg, &fa, NULL, (char *const *)argv, environ);
    posix_spawn_file_actions_destroy(&fa);
  }
  close(fds[0]);
  if (rc != 0) {
    v->pid = 0;
    close(fds[1]);
    return lc_fail(err, LC_E_IO, "video %s: cannot run %s: %s", v->path, v->ffmpeg, strerror(rc));
  }
  v->pipe = fds[1];
  v->width = w;
  v->height = h;
  return LC_OK;
}

/* Writes all of buf to fd; a reader that has gone is EPIPE, never a SIGPIPE
   that would kill the program: the signal is blocked during the write and,
   when the write raised it, taken back. 0, or an errno value. */
static int write_all(int fd, const uint8_t *buf, size_t len)
{
  sigset_t pipe_set, old, pending;
  sigemptyset(&pipe_set);
  sigaddset(&pipe_set, SIGPIPE);
  pthread_sigmask(SIG_BLOCK, &pipe_set, &old);
  sigpending(&pending);
  int was_pending = sigismember(&pending, SIGPIPE), e = 0;
  while (len > 0) {
    ssize_t w = write(fd, buf, len);
    if (w < 0 && errno == EINTR) continue;
    if (w < 0) {
      e = errno;
      break;
    }
    buf += w;
    len -= (size_t)w;
  }
  if (e == EPIPE && !was_pending) {
    const struct timespec none = {0, 0};
    while (sigtimedwait(&pipe_set, NULL, &none) < 0 && errno == EINTR) {}
  }
  pthread_sigmask(SIG_SETMASK, &old, NULL);
  return e;
}

/* Waits for ffmpeg: LC_OK when it exited with status 0, else LC_E_IO with its message. */
static int wait_ffmpeg(lc_Video *v, lc_Err *err)
{
  int status;
  pid_t r;
  while ((r = waitpid(v->pid, &status, 0)) < 0 && errno == EINTR) {}
  v->pid = 0;
  if (r < 0) return lc_fail(err, LC_E_IO, "video %s: lost ffmpeg: %s", v->path, strerror(errno));
  if (WIFEXITED(status) && WEXITSTATUS(status) == 0) return LC_OK;
  char buf[400];
  const char *msg = last_log_line(v->log, buf, sizeof buf);
  if (WIFEXITED(status))
    return lc_fail(err, LC_E_IO, "video %s: ffmpeg failed (exit status %d)%s%s", v->path, WEXITSTATUS(status),
                   *msg ? ": " : "", msg);
  return lc_fail(err, LC_E_IO, "video %s: ffmpeg was killed by signal %d", v->path, WTERMSIG(status));
}

static void close_pipe(lc_Video *v)
{
  if (v->pipe >= 0) close(v->pipe);
  v->pipe = -1;
}

int lc_video_add(lc_Video *v, const lc_Image *img, lc_Err *err)
{
  lc_Err mine;
  if (!err) err = &mine; /* the message is kept for the calls after a failure */
  if (v->failed) return lc_fail(err, LC_E_IO, "%s", v->failure);
  if (v->frames > 0 && (img->width != v->width || img->height != v->height))
    return lc_fail(err, LC_E_USAGE, "video %s: frame %llu is %ux%u, the video's frames are %ux%u", v->path,
                   (unsigned long long)v->frames + 1, img->width, img->height, v->width, v->height);
  int rc = v->pid ? LC_OK : start_ffmpeg(v, img->width, img->height, err);
  int e = rc == LC_OK ? write_all(v->pipe, img->rgba, (size_t)img->width * img->height * 4) : 0;
  if (e != 0) {
    close_pipe(v);
    if ((rc = wait_ffmpeg(v, err)) == LC_OK)
      rc = lc_fail(err, LC_E_IO, "video %s: ffmpeg stopped reading frames: %s", v->path, strerror(e));
  }
  if (rc != LC_OK) {
    v->failed = 1;
    snprintf(v->failure, sizeof v->failure, "%s", err->msg);
    return rc;
  }
  v->frames++;
  return LC_OK;
}

uint64_t lc_video_frames(const lc_Video *v) { return v->frames; }

static void free_video(lc_Video *v)
{
  if (v->log) fclose(v->log);
  free(v->path);
  free(v->ffmpeg);
  free(v);
}

int lc_video_finish(lc_Video *v, lc_Err *err)
{
  int rc = LC_OK;
  if (v->frames == 0 && !v->failed) rc = lc_fail(err, LC_E_USAGE, "video %s: no frames were added", v->path);
  close_pipe(v);
  if (v->pid) {
    int waited = wait_ffmpeg(v, err);
    if (rc == LC_OK) rc = waited;
  } else if (rc == LC_OK && v->failed) {
    rc = lc_fail(err, LC_E_IO, "%s", v->failure);
  }
  if (rc == LC_OK) rc = lc_atomic_commit(v->af, err);
  else lc_atomic_abort(v->af);
  free_video(v);
  return rc;
}

void lc_video_abort(lc_Video *v)
{
  if (!v) return;
  close_pipe(v);
  if (v->pid) {
    kill(v->pid, SIGTERM);
    while (waitpid(v->pid, NULL, 0) < 0 && errno == EINTR) {}
  }
  lc_atomic_abort(v->af);
  free_video(v);
}
