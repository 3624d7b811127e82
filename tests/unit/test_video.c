/* Video files (video.c) from C, with the real ffmpeg (/usr/bin/ffmpeg, or
   $FFMPEG): frames in, the file in place only after finish, read back by
   ffprobe; a frame of another size refused with the video still usable; abort,
   an empty video, a program that is not there and an ffmpeg that fails each
   leave nothing at the path or beside it; a reader gone mid-frame is an error,
   not a SIGPIPE. */
#include <dirent.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <unistd.h>

#include "check.h"
#include "lodcast.h"
#include "video.h"

static char dir[1024];
static const char *ffmpeg = "/usr/bin/ffmpeg";

/* Entries of dir whose names start with prefix. */
static int count_like(const char *prefix)
{
  DIR *d = opendir(dir);
  int n = 0;
  for (struct dirent *e; d && (e = readdir(d));) n += strncmp(e->d_name, prefix, strlen(prefix)) == 0;
  if (d) closedir(d);
  return n;
}

static lc_Image *frame(uint32_t w, uint32_t h, uint8_t shade)
{
  lc_Image *img = lc_image_new(w, h, NULL);
  if (!img) abort();
  memset(img->rgba, shade, (size_t)w * h * 4);
  return img;
}

/* ffprobe's "WxH,frames" of path's video stream, into out. */
static void probe(const char *path, char *out, size_t size)
{
  char cmd[2400];
  snprintf(cmd, sizeof cmd, "ffprobe -v error -count_frames -select_streams v:0 -show_entries "
           "stream=width,height,pix_fmt,nb_read_frames -of csv=p=0 '%s'", path);
  FILE *p = popen(cmd, "r");
  out[0] = '\0';
  if (p && fgets(out, (int)size, p)) out[strcspn(out, "\n")] = '\0';
  if (p) pclose(p);
}

static lc_VideoOptions options(void) { return (lc_VideoOptions){.ffmpeg = ffmpeg, .fps = 24, .crf = 18}; }

static void test_frames_in_file_out(void)
{
  char path[1200], got[128];
  snprintf(path, sizeof path, "%s/a.mp4", dir);
  lc_VideoOptions o = options();
  lc_Video *v = NULL;
  lc_Err err = {0};
  CHECK(lc_video_open(path, &o, &v, &err) == LC_OK, "open: %s", err.msg);
  if (!v) return;
  lc_Image *img = frame(40, 30, 90), *other = frame(30, 40, 90);
  for (int i = 0; i < 5; i++) CHECK(lc_video_add(v, img, &err) == LC_OK, "add %d: %s", i, err.msg);
  CHECK(lc_video_add(v, other, &err) == LC_E_USAGE && strstr(err.msg, "frame 6 is 30x40") &&
        strstr(err.msg, "40x30"), "another size: %s", err.msg);
  CHECK(lc_video_add(v, img, &err) == LC_OK, "the video goes on: %s", err.msg);
  CHECK(lc_video_frames(v) == 6, "%llu frames", (unsigned long long)lc_video_frames(v));
  CHECK(count_like("a.mp4") == 1 && access(path, F_OK) != 0, "only the temporary file before finish");
  CHECK(lc_video_finish(v, &err) == LC_OK, "finish: %s", err.msg);
  probe(path, got, sizeof got);
  CHECK(strcmp(got, "40,30,yuv420p,6") == 0, "ffprobe: %s", got);
  CHECK(count_like("a.mp4") == 1, "no temporary file left");
  lc_image_free(img);
  lc_image_free(other);
}

static void test_nothing_left(void)
{
  char path[1200];
  lc_Err err = {0};
  lc_Video *v = NULL;
  lc_Image *img = frame(64, 64, 10);
  lc_VideoOptions o = options();

  snprintf(path, sizeof path, "%s/aborted.mov", dir);
  CHECK(lc_video_open(path, &o, &v, &err) == LC_OK, "open: %s", err.msg);
  if (v) CHECK(lc_video_add(v, img, &err) == LC_OK, "add: %s", err.msg);
  lc_video_abort(v);
  CHECK(count_like("aborted") == 0, "abort leaves nothing");

  snprintf(path, sizeof path, "%s/empty.mkv", dir);
  CHECK(lc_video_open(path, &o, &v, &err) == LC_OK, "open: %s", err.msg);
  CHECK(v && lc_video_finish(v, &err) == LC_E_USAGE && strstr(err.msg, "no frames"), "empty: %s", err.msg);
  CHECK(count_like("empty") == 0, "an empty video leaves nothing");

  snprintf(path, sizeof path, "%s/missing.mp4", dir);
  o.ffmpeg = "/no/such/ffmpeg";
  CHECK(lc_video_open(path, &o, &v, &err) == LC_OK, "open: %s", err.msg);
  CHECK(v && lc_video_add(v, img, &err) == LC_E_IO && strstr(err.msg, "/no/such/ffmpeg"), "no program: %s", err.msg);
  CHECK(v && lc_video_finish(v, &err) == LC_E_IO && strstr(err.msg, "/no/such/ffmpeg"), "finish says it again: %s",
        err.msg);
  CHECK(count_like("missing") == 0, "nothing left without ffmpeg");

  /* a real ffmpeg failure: its output folder is gone; 8 MB frames fill the pipe */
  char sub[1100], cmd[1300];
  snprintf(sub, sizeof sub, "%s/sub", dir);
  snprintf(path, sizeof path, "%s/gone.mp4", sub);
  snprintf(cmd, sizeof cmd, "mkdir -p '%s'", sub);
  CHECK(system(cmd) == 0, "mkdir");
  o.ffmpeg = ffmpeg;
  lc_Image *big = frame(2048, 1024, 200);
  CHECK(lc_video_open(path, &o, &v, &err) == LC_OK, "open: %s", err.msg);
  snprintf(cmd, sizeof cmd, "rm -rf '%s'", sub);
  CHECK(system(cmd) == 0, "rm");
  int rc = LC_OK;
  for (int i = 0; i < 4 && rc == LC_OK && v; i++) rc = lc_video_add(v, big, &err);
  int fin = v ? lc_video_finish(v, &err) : LC_OK;
  CHECK(fin == LC_E_IO && strstr(err.msg, "ffmpeg failed (exit status") && strstr(err.msg, "gone.mp4"),
        "ffmpeg's failure: %s", err.msg);
  CHECK(access(sub, F_OK) != 0, "nothing re-created");
  lc_image_free(big);
  lc_image_free(img);
}

static void test_bad_options(void)
{
  lc_Err err = {0};
  lc_Video *v = (lc_Video *)1;
  lc_VideoOptions o = options();
  char path[1200];
  snprintf(path, sizeof path, "%s/a.avi", dir);
  CHECK(lc_video_open(path, &o, &v, &err) == LC_E_USAGE && !v && strstr(err.msg, ".mp4, .mov or .mkv"), "%s", err.msg);
  snprintf(path, sizeof path, "%s/b.mp4", dir);
  o.fps = 0;
  CHECK(lc_video_open(path, &o, &v, &err) == LC_E_USAGE && strstr(err.msg, "fps"), "%s", err.msg);
  o = options();
  o.crf = 52;
  CHECK(lc_video_open(path, &o, &v, &err) == LC_E_USAGE && strstr(err.msg, "crf"), "%s", err.msg);
  snprintf(path, sizeof path, "%s/no/such/c.mp4", dir);
  o = options();
  CHECK(lc_video_open(path, &o, &v, &err) == LC_E_IO && !v && strstr(err.msg, "no/such"), "%s", err.msg);
  CHECK(count_like("b.mp4") == 0 && count_like("a.avi") == 0, "nothing made");
}

int main(void)
{
  const char *base = getenv("LODCAST_TMP");
  snprintf(dir, sizeof dir, "%s/unit_video.XXXXXX", base && *base ? base : "/tmp");
  if (!mkdtemp(dir)) {
    perror("mkdtemp");
    return 1;
  }
  if (getenv("FFMPEG")) ffmpeg = getenv("FFMPEG");
  test_frames_in_file_out();
  test_nothing_left();
  test_bad_options();
  char cmd[1100];
  snprintf(cmd, sizeof cmd, "rm -rf '%s'", dir);
  if (system(cmd) != 0) fprintf(stderr, "could not remove %s\n", dir);
  return check_summary();
}
