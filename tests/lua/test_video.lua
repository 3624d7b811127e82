-- Tests of lodcast.video (src/lua_video.c, src/video.c) with the real ffmpeg,
-- each file read back with ffprobe (frame count, size, codec, pixel format) and
-- decoded again by ffmpeg to compare its pixels with the frames given. Run as
-- `lodcast tests/lua/test_video.lua` from the repository root; prints "ok NAME"
-- / "FAIL NAME: why" and "N passed, N failed"; exits non-zero on a failure.
--
-- Environment (set by tests/run.sh, with fallbacks for a run by hand):
-- LODCAST (the binary), LODCAST_TMP (scratch).

local format = string.format

package.path = lodcast.files.dirname(arg[0]) .. "/?.lua;" .. package.path
local harness = require "harness"
local test, expect, expect_error = harness.test, harness.expect, harness.expect_error

local quote, exists = lodcast.files.shell_quote, lodcast.files.exists
local LODCAST = os.getenv("LODCAST") or "build/lodcast"
local TMP = harness.scratch("lua_video")

-- nil, a message containing `want`, and the status name `code`.
local function expect_fail(want, code, what, ...)
  local value, msg, got = ...
  expect(value == nil, "%s: returned %s, expected nil", what, tostring(value))
  expect(type(msg) == "string" and msg:find(want, 1, true), "%s: message %q lacks %q", what, tostring(msg), want)
  expect(got == code, "%s: code %s, expected %s", what, tostring(got), code)
  return msg
end

-- The names in dir that start with `prefix` (the file and any temporary of it).
local function files_like(dir, prefix)
  local found = {}
  local p = io.popen("ls -a " .. quote(dir))
  for name in p:lines() do
    if name:sub(1, #prefix) == prefix then found[#found + 1] = name end
  end
  p:close()
  return found
end

-- ffprobe's view of the first video stream, frames counted by decoding.
local function probe(file)
  local p = io.popen("ffprobe -v error -count_frames -select_streams v:0 -show_entries "
                     .. "stream=codec_name,width,height,pix_fmt,nb_read_frames,r_frame_rate -of default=nw=1 "
                     .. quote(file) .. " 2>&1")
  local info = {}
  for line in p:lines() do
    local k, v = line:match("^([%w_]+)=(.*)$")
    if k then info[k] = tonumber(v) or v end
  end
  p:close()
  return info
end

-- A w x h frame: colour `rgb` with a white square whose corner moves with i.
local function frame(w, h, rgb, i)
  local img = lodcast.image.new(w, h, rgb)
  img:fill(4 + 2 * i, 4 + i, 12, 12, {1, 1, 1})
  return img
end

-- Frame n (1-based) of the video as a PNG, decoded by ffmpeg.
local function decode(file, n)
  local png = format("%s.%d.png", file, n)
  local ok = os.execute(format("ffmpeg -v error -y -i %s -vf %s -frames:v 1 %s", quote(file),
                               quote(format("select=eq(n\\,%d)", n - 1)), quote(png)))
  assert(ok, "ffmpeg could not decode frame " .. n)
  return assert(lodcast.image.load(png))
end

test("frames go in, ffprobe finds them: count, size, H.264, yuv420p, rate", function()
  local file = TMP .. "/plain.mp4"
  local v = assert(lodcast.video.open(file, {fps = 12}))
  expect(v.frames == 0 and not v.closed, "a new video: %d frames", v.frames)
  for i = 1, 10 do assert(v:add(frame(96, 64, {0.2, 0.4, 0.8}, i))) end
  expect(v.frames == 10, "frames %d", v.frames)
  expect(not exists(file), "the file appears only at close")
  assert(v:close())
  local info = probe(file)
  expect(info.codec_name == "h264" and info.pix_fmt == "yuv420p", "codec %s, pixels %s", tostring(info.codec_name),
         tostring(info.pix_fmt))
  expect(info.width == 96 and info.height == 64, "size %sx%s", tostring(info.width), tostring(info.height))
  expect(info.nb_read_frames == 10, "frames read back %s", tostring(info.nb_read_frames))
  expect(info.r_frame_rate == "12/1", "rate %s", tostring(info.r_frame_rate))
  local left = files_like(TMP, "plain.mp4")
  expect(#left == 1, "left beside it: %s", table.concat(left, ", "))
end)

test("the pixels come back: each decoded frame matches its image within dE76 3", function()
  local file = TMP .. "/pixels.mp4"
  local v = assert(lodcast.video.open(file))
  local images = {}
  for i = 1, 4 do
    images[i] = frame(64, 48, {0.1 + 0.2 * i, 0.5, 0.9 - 0.2 * i}, i)
    assert(v:add(images[i]))
  end
  assert(v:close())
  for i = 1, 4 do
    local d = lodcast.diff(decode(file, i), images[i]).de76
    expect(d.mean < 3, "frame %d: mean dE76 %.2f", i, d.mean)
  end
  -- the check can fail: frame 1 against frame 4's image is far off
  local d = lodcast.diff(decode(file, 1), images[4]).de76
  expect(d.mean > 10, "frame 1 against image 4: mean dE76 %.2f", d.mean)
end)

test("odd sizes are padded to even with one black column and row (yuv420p)", function()
  local file = TMP .. "/odd.mkv"
  local v = assert(lodcast.video.open(file, {fps = 24, crf = 10}))
  for i = 1, 3 do assert(v:add(frame(65, 49, {0.9, 0.9, 0.2}, i))) end
  assert(v:close())
  local info = probe(file)
  expect(info.width == 66 and info.height == 50 and info.nb_read_frames == 3, "%sx%s, %s frames",
         tostring(info.width), tostring(info.height), tostring(info.nb_read_frames))
  local img = decode(file, 2)
  local r, g = img:pixel(65, 20)
  local r2, g2 = img:pixel(30, 49)
  local r3, g3 = img:pixel(60, 40)
  expect(r < 40 and g < 40 and r2 < 40 and g2 < 40, "padding is black: %d,%d and %d,%d", r, g, r2, g2)
  expect(r3 > 180 and g3 > 180, "the frame is still yellow inside: %d,%d", r3, g3)
end)

test("a frame of another size is an error naming both sizes; the video goes on", function()
  local file = TMP .. "/sizes.mp4"
  local v = assert(lodcast.video.open(file))
  assert(v:add(frame(64, 48, {0.5, 0.5, 0.5}, 1)))
  expect_error(function() v:add(frame(48, 64, {0.5, 0.5, 0.5}, 1)) end, {"sizes.mp4", "frame 2 is 48x64", "64x48"},
               "mismatched size")
  assert(v:add(frame(64, 48, {0.5, 0.5, 0.5}, 2)))
  assert(v:close())
  expect(probe(file).nb_read_frames == 2, "two frames")
end)

test("close is idempotent; add after close is an error", function()
  local v = assert(lodcast.video.open(TMP .. "/closed.mp4"))
  assert(v:add(frame(32, 32, {1, 0, 0}, 1)))
  assert(v:close())
  expect(v:close() == true and v.closed, "a second close")
  expect_error(function() v:add(frame(32, 32, {1, 0, 0}, 1)) end, "closed lodcast.Video", "add after close")
  expect(tostring(v) == "lodcast.Video (closed)", "tostring %s", tostring(v))
end)

test("an unwritable path is nil, msg naming it, io; nothing is made", function()
  local file = TMP .. "/no/such/dir/a.mp4"
  expect_fail("no/such/dir", "io", "missing folder", lodcast.video.open(file))
  expect(not exists(TMP .. "/no"), "nothing made")
end)

test("ffmpeg missing: nil, msg saying so and how to install it", function()
  local msg = expect_fail("/no/such/ffmpeg", "io", "ffmpeg option", lodcast.video.open(TMP .. "/x.mp4",
                          {ffmpeg = "/no/such/ffmpeg"}))
  expect(msg:find("apt-get install ffmpeg", 1, true), "no install hint: %s", msg)
  -- and on a PATH without it, in a program of its own
  local script = TMP .. "/nopath.lua"
  local f = assert(io.open(script, "w"))
  f:write(format("print(select(2, lodcast.video.open(%q)))", TMP .. "/y.mp4"))
  f:close()
  local p = io.popen(format("env PATH=%s %s %s 2>&1", quote(TMP .. "/empty"), quote(LODCAST), quote(script)))
  local out = p:read("a")
  p:close()
  expect(out:find("cannot find the ffmpeg program 'ffmpeg' on PATH", 1, true), "without ffmpeg on PATH: %q", out)
  expect(not exists(TMP .. "/x.mp4") and not exists(TMP .. "/y.mp4") and #files_like(TMP, "x.mp4") == 0,
         "nothing made")
end)

test("ffmpeg's own failure is reported at add or close, with its message; nothing is left", function()
  -- the folder goes away after open: ffmpeg cannot create its output there.
  -- Frames of 4 MB fill the pipe, so a write meets the closed pipe (EPIPE,
  -- never a SIGPIPE that would end this program).
  local dir = TMP .. "/vanishing"
  lodcast.files.mkdir(dir)
  local v = assert(lodcast.video.open(dir .. "/gone.mp4"))
  assert(os.execute("rm -rf " .. quote(dir)))
  local msgs = {}
  for i = 1, 3 do
    local ok, msg = v:add(frame(1024, 1024, {0, 0, 1}, i))
    if not ok then
      msgs[#msgs + 1] = msg
      break
    end
  end
  local ok, msg, code = v:close()
  if not ok then msgs[#msgs + 1] = msg end
  expect(not ok and code == "io", "close after ffmpeg failed: %s %s", tostring(ok), tostring(msg))
  local all = table.concat(msgs, " | ")
  expect(all:find("ffmpeg failed (exit status", 1, true) and all:find("gone.mp4", 1, true), "messages: %s", all)
  expect(not exists(dir), "nothing re-created")
end)

test("a to-be-closed video: a normal exit finishes it, an error removes it", function()
  local good, bad = TMP .. "/scope_good.mp4", TMP .. "/scope_bad.mp4"
  do
    local v <close> = assert(lodcast.video.open(good))
    v:add(frame(32, 32, {0, 1, 0}, 1))
  end
  expect(probe(good).nb_read_frames == 1, "finished on leaving the block")
  local ok = pcall(function()
    local v <close> = assert(lodcast.video.open(bad))
    v:add(frame(32, 32, {0, 1, 0}, 1))
    error("the script failed")
  end)
  expect(not ok and #files_like(TMP, "scope_bad.mp4") == 0, "nothing left of a failed script's video")
end)

test("a script that exits without closing its video leaves nothing behind", function()
  local script = TMP .. "/exits.lua"
  local f = assert(io.open(script, "w"))
  f:write(format([[
local v = assert(lodcast.video.open(%q))
assert(v:add(lodcast.image.new(32, 32)))
os.exit(0)
]], TMP .. "/exits.mp4"))
  f:close()
  expect(os.execute(format("%s %s", quote(LODCAST), quote(script))), "the script ran")
  local left = files_like(TMP, "exits.mp4")
  expect(#left == 0, "left: %s", table.concat(left, ", "))
end)

test("a video without frames is refused at close and leaves nothing", function()
  local v = assert(lodcast.video.open(TMP .. "/empty.mp4"))
  expect_fail("no frames", "usage", "empty close", v:close())
  expect(#files_like(TMP, "empty.mp4") == 0, "nothing left")
end)

test("bad arguments are errors", function()
  expect_error(function() lodcast.video.open(TMP .. "/a.avi") end, {"a.avi", ".mp4, .mov or .mkv"}, "extension")
  expect_error(function() lodcast.video.open(TMP .. "/a.mp4", {fps = 0}) end, "fps", "fps 0")
  expect_error(function() lodcast.video.open(TMP .. "/a.mp4", {crf = 60}) end, "crf", "crf 60")
  expect_error(function() lodcast.video.open(TMP .. "/a.mp4", {frame_rate = 24}) end, "unknown option 'frame_rate'",
               "unknown option")
  local v = assert(lodcast.video.open(TMP .. "/arg.mp4"))
  expect_error(function() v:add("not an image") end, "lodcast.Image", "add a string")
  v:close()
  expect(#files_like(TMP, "a.") == 0, "nothing made by bad calls")
end)

harness.finish()
