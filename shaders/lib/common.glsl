#ifndef SLAIM_COMMON_GLSL
#define SLAIM_COMMON_GLSL
#include "interface.h"

layout(local_size_x_id = SLAIM_SPEC_LOCAL_SIZE_X) in;

// Item index of a dispatch folded into a 2-D grid by Recorder::dispatch_items.
uint slaim_group_index() { return gl_WorkGroupID.y * gl_NumWorkGroups.x + gl_WorkGroupID.x; }
uint slaim_global_index() { return slaim_group_index() * gl_WorkGroupSize.x + gl_LocalInvocationID.x; }

#endif
