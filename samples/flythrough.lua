-- A keyframed fly-through of the bundled CT chest, rendered into an MP4 video.
--
--   lodcast [--quiet] samples/flythrough.lua [OUT_DIR] [FRAMES] [png]
--
-- OUT_DIR (default out/flythrough) receives ct-chest.lcv (preprocessed from
-- samples/data on the first run) and flythrough.mp4 (H.264, yuv420p, 12 frames
-- a second: lodcast.video, which needs the ffmpeg program); FRAMES defaults to
-- 24; `png` also writes each frame as frame_0001.png ... frame_NNNN.png. The
-- camera starts behind the patient, high, swings round the side and low past
-- the front, then flies in and zooms onto the heart. On a terminal a bar shows
-- frame i of n and the time left (lodcast.progress; --quiet turns it off);
-- elsewhere each frame gets a line.

local path = lodcast.path

local out_dir = arg[1] or "out/flythrough"
local frames = math.tointeger(tonumber(arg[2] or "24"))
if not frames or frames < 1 then error("FRAMES must be a positive integer, got " .. tostring(arg[2]), 0) end
if arg[3] and arg[3] ~= "png" then error("the third argument can only be png, got " .. arg[3], 0) end
local write_png = arg[3] == "png"
local SIZE = 256

package.path = lodcast.files.dirname(arg[0]) .. "/?.lua;" .. package.path
local chest = require "chest"

local vol = chest.open(out_dir)

-- World (patient) mm, as the file places the scan: the body's axes from its space.
local centre = chest.centre(vol)
local FRONT, SIDE, HEAD = chest.axes(vol)

-- The point `front`, `side`, `head` mm from the centre along the body's axes.
local function body(front, side, head)
  local p = {}
  for i = 1, 3 do p[i] = centre[i] + front * FRONT[i] + side * SIDE[i] + head * HEAD[i] end
  return p
end

local heart = body(30, 20, -20)
local fly = path.keyframes{
  {eye = body(-800, -300, 320), target = centre, up = HEAD, fov = 32}, -- behind, high
  {eye = body(0, -880, 80), target = centre, up = HEAD, fov = 30},     -- the side
  {eye = body(720, -600, -240), target = centre, up = HEAD, fov = 32}, -- front, low
  {eye = body(880, 120, 60), target = centre, up = HEAD, fov = 28},     -- the front
  {eye = body(600, 50, -10), target = heart, up = HEAD, fov = 20},      -- in, onto the heart
}

local renderer = lodcast.renderer{width = SIZE, height = SIZE}
print(string.format("%d frames of %dx%d on %s", frames, SIZE, SIZE, renderer.device))
local movie = out_dir .. "/flythrough.mp4"
local video <close> = assert(lodcast.video.open(movie, {fps = 12}))
local bar <close> = lodcast.progress(frames, "flythrough")
local total = 0
for i, camera in ipairs(fly:sample(frames)) do
  local img = renderer:render(vol, {camera = camera, tf = "ct-skin-bone"})
  assert(video:add(img))
  if write_png then assert(img:save(string.format("%s/frame_%04d.png", out_dir, i))) end
  total = total + img.stats.ms.total
  bar:step()
  if not bar.shown then print(string.format("frame %d/%d  %7.1f ms", i, frames, img.stats.ms.total)) end
end
bar:done()
assert(video:close())
print(string.format("%d frames in %.1f s (%.1f ms per frame) -> %s", frames, total / 1000, total / frames, movie))
