/* What of a volume is on the device across frames: the packed brick atlas (its
   octree buddy allocator and the device buffer), the block -> (offset, level)
   table with each block's II neighbourhood edges, and the value ranges per cell
   (a quarter block along each axis) that empty-space skipping reads, taken from
   the resident bricks as they are uploaded. When a new selection changes only
   some blocks' levels, only those bricks are freed, placed and written (from
   the block cache through a bounded stage, one clEnqueueWriteBuffer per run of
   atlas neighbours), and only the table entries of those blocks and their 26
   neighbours are rewritten; when the free space is there but in pieces, the
   bricks are first slid down the atlas on the device. Bricks come
   from the stream (stream.h): the render thread asks for what it needs and
   waits only for what is not decoded yet. The ray caster (raycast.c) owns the
   kernels and the frame. Single-threaded: one caller at a time. */
#ifndef LC_RESIDENT_H
#define LC_RESIDENT_H

#include <stdint.h>

#include "../kernels/lc_shared.h"
#include "brickfile.h"
#include "clcontext.h"
#include "stream.h"
#include "lodcast.h"

typedef struct lc_Resident lc_Resident;

/* What one frame wants resident. */
typedef struct lc_ResidentFrame {
  const uint8_t *wanted;            /* per row-major block: a level (no culled marks) */
  const uint8_t *culled;            /* per block: 1 when it is not drawn, its wanted level (the
                                       coarsest) only standing in for II's neighbours; NULL: none */
  const double *priority;           /* per block: larger is uploaded (and read) first */
  int progressive;                  /* place what is cached now (coarser where the wanted level is
                                       not) instead of waiting for the wanted levels */
  const lc_StreamRequest *prefetch; /* for the frames to come, below this frame's priorities
                                       (at most nblocks are kept) */
  uint32_t nprefetch;
  uint64_t atlas_cap;               /* bytes a new atlas's headroom may not take it beyond (0: none) */
} lc_ResidentFrame;

/* What one lc_resident_update did. */
typedef struct lc_ResidentStats {
  uint32_t blocks_uploaded;         /* bricks written to the device */
  uint32_t writes;                  /* clEnqueueWriteBuffer calls they took (neighbours share one) */
  uint64_t bytes_uploaded;
  uint32_t table_writes;            /* block-table entries written to the device */
  uint32_t at_wanted;               /* blocks whose wanted level is the one in the atlas */
  int rebuilt;                      /* the atlas was made anew (new volume, no room left, or over the cap) */
  int compacted;                    /* the bricks were slid down the atlas to make room */
  uint32_t bricks_moved;            /* by that compaction (one copy within the buffer each) */
  uint64_t bytes_moved;
  uint64_t atlas_bytes;             /* size of the device atlas */
  uint64_t atlas_used;              /* bytes of it the placed bricks take */
  double fragmentation;             /* share of the free atlas outside whole free slots */
} lc_ResidentStats;

/* An empty residency on cl's device; cl must outlive it. NULL when out of memory. */
lc_Resident *lc_resident_new(const lc_CLContext *cl);

/* Releases the device buffers and host tables; NULL is fine. */
void lc_resident_free(lc_Resident *res);

/* Makes f's levels of b resident, the bricks coming from stream's cache (b
   must be the stream's volume). The same volume with some levels changed is
   updated in place; a change that fits the atlas's free space but not its free
   slots first slides the bricks down on the device (compaction); a new volume,
   or a change the atlas has no room for, makes a new atlas packed for the
   wanted selection (from the cache, never a second full copy of the atlas in
   memory). In complete mode every block ends
   at its wanted level, waiting for the workers where needed; in progressive
   mode no wait happens and missing levels stay requested. An atlas larger than
   the device allows is LC_E_NOMEM naming both sizes; a brick the workers
   cannot read fails with their error naming it. On failure the residency is
   empty (the next update starts afresh), no brick is held, and err is set.
   stats may be NULL. */
int lc_resident_update(lc_Resident *res, const lc_Brick *b, lc_Stream *stream, const lc_ResidentFrame *f,
                       lc_ResidentStats *stats, lc_Err *err);

/* The device atlas and block table (lc_BrickRef per row-major block) of the
   last successful update. */
cl_mem lc_resident_atlas(const lc_Resident *res);
cl_mem lc_resident_table(const lc_Resident *res);

/* Stored values per cell of a block (LC_CELLS, lc_shared.h): 256 bytes, held
   twice per block (the brick's own cells and what reconstruction there mixes). */
typedef struct lc_CellRanges {
  uint16_t lo[LC_CELLS], hi[LC_CELLS];
} lc_CellRanges;

/* Per row-major block and cell, the smallest and largest stored value that
   reconstruction in that cell can mix (the resident levels of the block and
   of the neighbours II weighs there). */
const lc_CellRanges *lc_resident_cell_reach(const lc_Resident *res);

#endif
