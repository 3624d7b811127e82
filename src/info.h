/* `lodcast info`: a brick file's header, sizes per level and one block's metadata. */
#ifndef LC_INFO_H
#define LC_INFO_H

#include <stdio.h>

#include "brickfile.h"

/* Prints the summary of b, as text or as one JSON object. */
void lc_info_print(FILE *out, const lc_Brick *b, int json);

/* Prints table entry `block` of b (its position, range, mean, RMS per level,
   frame sizes, histogram); LC_E_RANGE when there is no such block. */
int lc_info_print_block(FILE *out, const lc_Brick *b, uint32_t block, int json, lc_Err *err);

#endif
