/* Video files: frames of one size encoded as H.264 in yuv420p (what every
   player and browser plays) by an ffmpeg process, which reads raw RGBA frames
   on a pipe. The ffmpeg program, not libavcodec, so the build and the library
   need nothing new: only a script that writes video needs ffmpeg installed.
   The file is written under a temporary name beside the destination
   (atomic_file.h) and renamed into place only when ffmpeg has finished with
   exit status 0: a failed or abandoned video leaves nothing behind. yuv420p
   needs even sizes: a frame of odd width or height gets one black column or
   row at its right or bottom edge. */
#ifndef LC_VIDEO_H
#define LC_VIDEO_H

#include "lodcast.h"

/* A video being written; ended by lc_video_finish or lc_video_abort, which
   free it. */
typedef struct lc_Video lc_Video;

typedef struct lc_VideoOptions {
  const char *ffmpeg; /* the program's path (absolute, or relative to the working directory) */
  double fps;         /* frames per second, 0 < fps <= 1000 */
  int crf;            /* x264's constant rate factor, 0 (lossless) .. 51; 18 looks lossless */
} lc_VideoOptions;

/* Starts a video at path, whose name must end in .mp4, .mov or .mkv (the
   container). Creates the temporary file and checks the options; ffmpeg starts
   with the first frame, whose size every frame then has. On failure *out is
   NULL, nothing is created and err says why: LC_E_USAGE (options, extension),
   LC_E_IO (path's directory, naming it), LC_E_NOMEM. */
int lc_video_open(const char *path, const lc_VideoOptions *opt, lc_Video **out, lc_Err *err);

/* Appends img as the next frame. LC_E_USAGE when its size is not the first
   frame's (v stays usable); LC_E_IO when ffmpeg cannot be started or stops
   taking frames (its own message in err): v is then failed, and only abort or
   finish (which fails again) are left. */
int lc_video_add(lc_Video *v, const lc_Image *img, lc_Err *err);

/* Frames added so far. */
uint64_t lc_video_frames(const lc_Video *v);

/* Ends the stream, waits for ffmpeg and, when it exited with status 0, puts
   the file at its path; frees v whatever happens. A video without frames is
   LC_E_USAGE. On any failure (LC_E_IO with ffmpeg's last message) the
   temporary file is removed and a file already at path is untouched. */
int lc_video_finish(lc_Video *v, lc_Err *err);

/* Stops ffmpeg, removes the temporary file and frees v; path is untouched.
   NULL is fine. */
void lc_video_abort(lc_Video *v);

#endif
