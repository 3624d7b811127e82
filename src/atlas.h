/* Slot allocation in the packed brick atlas: an octree buddy allocator. The
   atlas is `slots` B^3 slots; a slot holds one L0 brick or 8 L1 bricks, each of
   those 8 L2 bricks, and so on, so bricks of mixed levels pack without gaps
   and a freed brick merges with its 7 free buddies. A request takes the lowest
   free node, so bricks gather at the start and compaction can slide them down
   in place. Offsets are in voxels. */
#ifndef LC_ATLAS_H
#define LC_ATLAS_H

#include <stdint.h>

typedef struct lc_Atlas lc_Atlas;

/* An allocator of `slots` slots for bricks of edge `block` with `levels` levels;
   NULL when out of memory or when slots * block^3 does not fit 32 bits. */
lc_Atlas *lc_atlas_new(uint32_t slots, uint32_t block, int levels);

/* Frees a; NULL is fine. */
void lc_atlas_free(lc_Atlas *a);

/* Voxel offset of a new brick of level `level`, or -1 when the atlas is full. */
int64_t lc_atlas_alloc(lc_Atlas *a, int level);

/* Returns a brick allocated at `offset` with `level`; merges free buddies. */
void lc_atlas_release(lc_Atlas *a, uint32_t offset, int level);

/* Voxels in use, and in all. */
uint64_t lc_atlas_used(const lc_Atlas *a);
uint64_t lc_atlas_capacity(const lc_Atlas *a);

/* The share of the free voxels outside whole free slots: what a full-resolution
   brick cannot use (0 when every free voxel is in a free slot, or none is free). */
double lc_atlas_fragmentation(const lc_Atlas *a);

/* One brick of a compaction: where it is, its level, where it goes, and the
   caller's name for it. */
typedef struct lc_AtlasMove {
  uint32_t from, to;
  int level;
  uint32_t id;
} lc_AtlasMove;

/* Sorts moves by `from`: address order, in which compaction plans and uploads
   write the atlas. */
void lc_atlas_sort_moves(lc_AtlasMove *moves, uint32_t n);

/* Packs the n bricks in use (every one of them, each listed once) towards the
   start of the atlas: sorts moves by `from` and sets each `to`, never above its
   `from`, so copying the bricks in that order overwrites only bricks already
   copied (aligned ranges of one size never partly overlap). The allocator then
   describes the new layout. Returns 0, or -1 (out of memory) with the allocator
   in no defined state: make a new one. */
int lc_atlas_compact(lc_Atlas *a, lc_AtlasMove *moves, uint32_t n);

/* The fewest slots that hold count[k] bricks of each level k (they pack
   exactly: every brick size divides the slot). */
uint32_t lc_atlas_slots_for(const uint32_t *count, uint32_t block, int levels);

#endif
