-- What the measuring scripts (bench_*.lua, figure_sampling.lua, tradeoff_common.lua)
-- share: the median of their timings, and where a volume's box sits.
--
--   local measure = dofile(lodcast.files.dirname(arg[0]) .. "/measure.lua")

local measure = {}

-- The median of a list of numbers (the list is left as it was); 0 for an empty list.
function measure.median(list)
  local s = {table.unpack(list)}
  table.sort(s)
  local n = #s
  if n == 0 then return 0 end
  return n % 2 == 1 and s[(n + 1) // 2] or 0.5 * (s[n // 2] + s[n // 2 + 1])
end

-- The centre of the volume's world box (mm) and the radius of its bounding sphere.
function measure.centre_radius(vol) return vol.center, vol.radius end

return measure
