/* The sizes of the search's state and its parts (docs/reloc.md "Memory"), as the sizes of these
 * arrays in the object file: sizes.sh reads them with nm, so nothing has to run on the target. */
#include "lineloc/reloc.h"

#define SIZE_OF(name, expr) char size_##name[expr]

SIZE_OF(reloc_t, sizeof(lloc_reloc_t));
SIZE_OF(gen_seg, sizeof(((lloc_reloc_t *)0)->gen_seg));
SIZE_OF(seg_t, sizeof(lloc_reloc_seg_t));
SIZE_OF(hyp, sizeof(((lloc_reloc_t *)0)->hyp));
SIZE_OF(hyp_t, sizeof(lloc_reloc_hyp_t));
SIZE_OF(gen, sizeof(((lloc_reloc_t *)0)->gen));
SIZE_OF(win_t, sizeof(lloc_reloc_win_t));
SIZE_OF(order, sizeof(((lloc_reloc_t *)0)->order));
SIZE_OF(bucket_start, sizeof(((lloc_reloc_t *)0)->bucket_start));
SIZE_OF(runs, sizeof(((lloc_reloc_t *)0)->run_lo_m) + sizeof(((lloc_reloc_t *)0)->run_hi_m));
SIZE_OF(cfg_t, sizeof(lloc_reloc_cfg_t));
SIZE_OF(result_t, sizeof(lloc_reloc_result_t));
