/* What of a volume is on the device across frames: the packed brick atlas (its
   octree buddy allocator and the device buffer), the block -> (offset, level)
   table with each block's II neighbourhood edges, and the neighbourhood value
   ranges that empty-space skipping reads. When a new selection changes only
   some blocks' levels, only those bricks are freed, placed, read and written
   (one clEnqueueWriteBuffer each), and only the table entries of those blocks
   and their 26 neighbours are rewritten; the ray caster (raycast.c) owns the
   kernels and the frame. Single-threaded: one caller at a time. */
#ifndef LC_RESIDENT_H
#define LC_RESIDENT_H

#include <stdint.h>

#include "brickfile.h"
#include "clcontext.h"
#include "lodcast.h"

typedef struct lc_Resident lc_Resident;

/* What one lc_resident_update did. */
typedef struct lc_ResidentStats {
  uint32_t bricks_read;   /* bricks decoded from the file */
  uint32_t atlas_writes;  /* atlas ranges written to the device */
  uint32_t table_writes;  /* block-table entries written to the device */
  int rebuilt;            /* the atlas was made anew (new volume, or no room left) */
  uint64_t atlas_bytes;   /* size of the device atlas */
} lc_ResidentStats;

/* An empty residency on cl's device; cl must outlive it. NULL when out of memory. */
lc_Resident *lc_resident_new(const lc_CLContext *cl);

/* Releases the device buffers and host copies; NULL is fine. */
void lc_resident_free(lc_Resident *res);

/* Makes levels (per row-major block of b, each a level of b; no culled marks)
   resident. The same volume with some levels changed is updated in place; a new
   volume, or a change the atlas has no room for, rebuilds the atlas packed for
   exactly this selection. An atlas larger than the device allows is LC_E_NOMEM
   naming both sizes. On failure the residency is empty (the next update
   rebuilds) and err is set. stats may be NULL. */
int lc_resident_update(lc_Resident *res, const lc_Brick *b, const uint8_t *levels, lc_ResidentStats *stats,
                       lc_Err *err);

/* The device atlas and block table (lc_BrickRef per row-major block) of the
   last successful update. */
cl_mem lc_resident_atlas(const lc_Resident *res);
cl_mem lc_resident_table(const lc_Resident *res);

/* Per row-major block, the smallest and largest stored value among the block
   and its 26 neighbours (what reconstruction near it can mix): lo[i], hi[i]. */
void lc_resident_value_ranges(const lc_Resident *res, const uint32_t **lo, const uint32_t **hi);

#endif
