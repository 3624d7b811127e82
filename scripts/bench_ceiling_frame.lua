-- lodcast's side of make bench-ceiling: one frame at L0 with NB sampling, in a
-- process of its own, with the arguments build/bench/bench_ceiling takes:
--
--   lodcast scripts/bench_ceiling_frame.lua FILE.lcv --tf=V,R,G,B,A[,...] --eye=X,Y,Z
--       --target=X,Y,Z [--up=0,0,1] [--fov=30 | --ortho=H] [--size=512] [--png=OUT.png]
--
-- Prints {"samples": N, "ms_render": T} for the second of two renders of the frame:
-- the first builds the kernel and fills the atlas, and PoCL loads the kernel's
-- binary at its first launch, inside the time ms.render measures.
local file = arg[1]
local opt = {up = "0,0,1", fov = "30", size = "512"}
for i = 2, #arg do
  local k, v = arg[i]:match("^%-%-(%w+)=(.*)$")
  if not k then error("bench_ceiling_frame: bad argument " .. arg[i], 0) end
  opt[k] = v
end

local function numbers(text)
  local list = {}
  for n in text:gmatch("[^,]+") do list[#list + 1] = assert(tonumber(n), "not a number: " .. n) end
  return list
end

local flat, points = numbers(assert(opt.tf, "--tf is required")), {}
for i = 1, #flat, 5 do points[#points + 1] = {table.unpack(flat, i, i + 4)} end
local camera = {eye = numbers(opt.eye), target = numbers(opt.target), up = numbers(opt.up)}
if opt.ortho then camera.ortho_height = tonumber(opt.ortho) else camera.fov = tonumber(opt.fov) end

local size = tonumber(opt.size)
local renderer = assert(lodcast.renderer{width = size, height = size})
local vol = assert(lodcast.open(file))
local frame = {camera = camera, tf = lodcast.tf(points), step = 0.5, sampling = "nb", level = 0}
assert(renderer:render(vol, frame))
local img = assert(renderer:render(vol, frame))
if opt.png then assert(img:save(opt.png)) end
print(string.format('{"samples": %d, "ms_render": %.3f}', img.stats.samples, img.stats.ms.render))
