// rubble's fix styles, as LIGGGHTS lists its own in style_fix.h: each header holds its class and,
// under FIX_CLASS, one `FixStyle(name,Class)` line. fix_styles.cpp includes this file twice (the
// classes, then the FixStyle lines as registrations), as LIGGGHTS' Modify does with style_fix.h.
// A new fix style: a header in that form, and one line here.
#include "far_field.h"  // rubble/farfield: far-field freezing
#include "run_guard.h"  // rubble/guard: numerical-instability guards
#include "sync_fix.h"   // rubble/sync: the bond model's hooks (pre_exchange, pre_force)
