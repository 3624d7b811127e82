/* The mapping from input values to the brick file's stored type: u8 for 8-bit
   input, u16 for the rest. Integer data whose range fits is stored exactly
   (step 1); wider or float data is mapped linearly from its value range, or
   from the part of it that prep's --range keeps (the rest clamped). */
#ifndef LC_QUANTIZE_H
#define LC_QUANTIZE_H

#include <stddef.h>
#include <stdint.h>

#include "source.h"
#include "voxel.h"


/* Called with bytes done so far of total during long passes; may be NULL. */
typedef void (*lc_ProgressFn)(void *ctx, uint64_t done, uint64_t total);

/* Streams the whole source once to find its value range (NaN or Inf is an
   LC_E_RANGE error naming the first such voxel), chooses the mapping, and
   rewinds the source. range (NULL: LC_RANGE_ALL), checked by
   lc_quant_check_range, clamps the values the mapping covers: to its values,
   counting the voxels outside in the same pass, or to its percentiles, found
   exactly (the value of rank floor(p / 100 * (n - 1)) of the n voxels sorted)
   from a histogram in that pass and one more pass over the source. On failure
   q is unset and the source's position unknown. */
int lc_quant_scan(lc_Source *src, const lc_PrepRange *range, lc_Quant *q, lc_ProgressFn progress,
                  void *progress_ctx, lc_Err *err);

/* Parses "LO,HI" or "pA,pB" into out: LC_OK, or LC_E_USAGE naming --range
   (out unchanged) as lc_prep_parse_range says. */
int lc_quant_parse_range(const char *spec, lc_PrepRange *out, lc_Err *err);

/* LC_OK, or LC_E_USAGE naming --range: bounds not finite, lo >= hi, or
   percentiles outside 0..100. */
int lc_quant_check_range(const lc_PrepRange *r, lc_Err *err);

/* The mapping for a known range (what lc_quant_scan chooses after its pass),
   without a clamp (q->range is LC_RANGE_ALL). */
void lc_quant_choose(const lc_SourceInfo *info, double min, double max, lc_Quant *q);

/* 1 when the stored voxels are the input's own (u8 or u16 input, not shifted
   or scaled): lc_quant_apply is then a copy, which callers may skip. */
int lc_quant_is_identity(const lc_Quant *q, const lc_SourceInfo *info);

/* Converts n voxels of src's type (host order) to the stored type. */
void lc_quant_apply(const lc_Quant *q, const lc_SourceInfo *info, const void *in, size_t n,
                    void *out);

#endif
