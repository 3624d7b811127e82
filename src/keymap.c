/* Open addressing with linear probing keyed on lc_BrickKey (keymap.h). */
#include "keymap.h"

#include <stdlib.h>
#include <string.h>

enum { FIRST_CAPACITY = 16 };

uint64_t lc_brick_key_hash(lc_BrickKey key)
{
  /* splitmix64's finaliser: entries and levels are small, dense numbers, and
     linear probing needs their neighbours scattered over the whole table. */
  uint64_t x = (uint64_t)key.entry << 32 | key.level;
  x = (x ^ (x >> 30)) * 0xbf58476d1ce4e5b9ull;
  x = (x ^ (x >> 27)) * 0x94d049bb133111ebull;
  return x ^ (x >> 31);
}

int lc_brick_key_equal(lc_BrickKey a, lc_BrickKey b) { return a.entry == b.entry && a.level == b.level; }

void lc_keymap_free(lc_KeyMap *m)
{
  free(m->slots);
  *m = (lc_KeyMap){0};
}

static size_t home_of(const lc_KeyMap *m, lc_BrickKey key)
{
  return (size_t)lc_brick_key_hash(key) & (m->capacity - 1);
}

/* The slot holding key, or the empty slot where it would go; capacity > 0. */
static size_t probe(const lc_KeyMap *m, lc_BrickKey key)
{
  size_t i = home_of(m, key);
  while (m->slots[i].used && !lc_brick_key_equal(m->slots[i].key, key)) i = (i + 1) & (m->capacity - 1);
  return i;
}

int lc_keymap_get(const lc_KeyMap *m, lc_BrickKey key, uint32_t *value)
{
  if (m->count == 0) return 0;
  const lc_KeySlot *s = &m->slots[probe(m, key)];
  if (!s->used) return 0;
  if (value) *value = s->value;
  return 1;
}

/* Rehashes into twice the slots (FIRST_CAPACITY at first); -1 when out of memory. */
static int grow(lc_KeyMap *m)
{
  size_t capacity = m->capacity ? 2 * m->capacity : FIRST_CAPACITY;
  if (capacity > SIZE_MAX / sizeof *m->slots) return -1;
  lc_KeyMap bigger = {.slots = calloc(capacity, sizeof *m->slots), .capacity = capacity, .count = m->count};
  if (!bigger.slots) return -1;
  for (size_t i = 0; i < m->capacity; i++)
    if (m->slots[i].used) bigger.slots[probe(&bigger, m->slots[i].key)] = m->slots[i];
  free(m->slots);
  *m = bigger;
  return 0;
}

int lc_keymap_put(lc_KeyMap *m, lc_BrickKey key, uint32_t value)
{
  if (m->capacity > 0) {
    lc_KeySlot *s = &m->slots[probe(m, key)];
    if (s->used) {
      s->value = value;
      return LC_OK;
    }
  }
  /* At most half full, so probes stay a few slots long. */
  if (2 * (m->count + 1) > m->capacity && grow(m) != 0) return LC_E_NOMEM;
  m->slots[probe(m, key)] = (lc_KeySlot){.key = key, .value = value, .used = 1};
  m->count++;
  return LC_OK;
}

/* 1 when home lies cyclically in (hole, j]: the key at j may not move back into hole. */
static int home_between(size_t hole, size_t j, size_t home)
{
  return hole <= j ? hole < home && home <= j : hole < home || home <= j;
}

int lc_keymap_remove(lc_KeyMap *m, lc_BrickKey key)
{
  if (m->count == 0) return 0;
  size_t hole = probe(m, key), mask = m->capacity - 1;
  if (!m->slots[hole].used) return 0;
  /* Backward shift: pull later keys of the run into the hole, so that every
     key stays reachable from its home without a tombstone. */
  for (size_t j = (hole + 1) & mask; m->slots[j].used; j = (j + 1) & mask) {
    if (home_between(hole, j, home_of(m, m->slots[j].key))) continue;
    m->slots[hole] = m->slots[j];
    hole = j;
  }
  m->slots[hole].used = 0;
  m->count--;
  return 1;
}

void lc_keymap_clear(lc_KeyMap *m)
{
  if (m->slots) memset(m->slots, 0, m->capacity * sizeof *m->slots);
  m->count = 0;
}
