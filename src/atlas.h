/* Slot allocation in the packed brick atlas: an octree buddy allocator. The
   atlas is `slots` B^3 slots; a slot holds one L0 brick or 8 L1 bricks, each of
   those 8 L2 bricks, and so on, so bricks of mixed levels pack without gaps
   and a freed brick merges with its 7 free buddies. Offsets are in voxels. */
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

/* Voxels in use. */
uint64_t lc_atlas_used(const lc_Atlas *a);

/* The fewest slots that hold count[k] bricks of each level k (they pack
   exactly: every brick size divides the slot). */
uint32_t lc_atlas_slots_for(const uint32_t *count, uint32_t block, int levels);

#endif
