/* A hash map from lc_BrickKey to a 32-bit value, the index under the block
   cache, the request queue and the stream's failure records: open addressing
   with linear probing on a 64-bit mix of the key, grown to stay at most half
   full, and deletion by backward shift, so no tombstones pile up however many
   keys come and go. Not thread-safe: its owner locks. */
#ifndef LC_KEYMAP_H
#define LC_KEYMAP_H

#include <stddef.h>
#include <stdint.h>

#include "cache.h"

typedef struct lc_KeySlot {
  lc_BrickKey key;
  uint32_t value;
  uint32_t used;
} lc_KeySlot;

/* Owned by its user, who embeds it; zero-initialised it is an empty map. */
typedef struct lc_KeyMap {
  lc_KeySlot *slots;   /* capacity of them, a power of two, or NULL while empty */
  size_t capacity, count;
} lc_KeyMap;

/* The 64-bit mix of (entry, level) every table keyed on blocks uses. */
uint64_t lc_brick_key_hash(lc_BrickKey key);

/* 1 when two keys name the same level of the same block. */
int lc_brick_key_equal(lc_BrickKey a, lc_BrickKey b);

/* Frees the slots and leaves m empty (usable again). */
void lc_keymap_free(lc_KeyMap *m);

/* 1 and *value set when key is present (value may be NULL), else 0. */
int lc_keymap_get(const lc_KeyMap *m, lc_BrickKey key, uint32_t *value);

/* Sets key's value, adding key when absent. Returns LC_OK, or LC_E_NOMEM when
   the map had to grow and could not (m is unchanged then); replacing the value
   of a present key never fails. */
int lc_keymap_put(lc_KeyMap *m, lc_BrickKey key, uint32_t value);

/* Removes key; 1 when it was present. */
int lc_keymap_remove(lc_KeyMap *m, lc_BrickKey key);

/* Removes every key, keeping the slots for reuse. */
void lc_keymap_clear(lc_KeyMap *m);

#endif
