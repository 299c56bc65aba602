// Where a group's own-depth image lies (plan.Placement, passes.Own): a texel is a target pixel plus the shift,
// and only pixels within the rect (x0, y0, x1, y1, exclusive) are the group's; the rest of the texture holds
// other groups, so a structure is not there.
bool in_rect(ivec2 p, ivec4 rect) { return all(greaterThanEqual(p, rect.xy)) && all(lessThan(p, rect.zw)); }
