-- Tests of lua/lodcast/path.lua. Run from the repository root with lua/?.lua
-- on package.path; prints "ok NAME" / "FAIL NAME: why" and "N passed, N failed".

local path = require "lodcast.path"

local format = string.format
local sqrt, abs, deg, rad = math.sqrt, math.abs, math.deg, math.rad

package.path = lodcast.files.dirname(arg[0]) .. "/?.lua;" .. package.path
local harness = require "harness"
local test, expect = harness.test, harness.expect

local function near(a, b, tol, what)
  expect(abs(a - b) <= tol, "%s: %.17g, expected %.17g (tol %g)", what, a, b, tol)
end

-- Vector arithmetic of the tests' own, so the module is not checked by itself.
local function sub(a, b) return {a[1] - b[1], a[2] - b[2], a[3] - b[3]} end
local function dot(a, b) return a[1] * b[1] + a[2] * b[2] + a[3] * b[3] end
local function len(a) return sqrt(dot(a, a)) end
local function dist(a, b) return len(sub(a, b)) end
local function unit(a) local l = len(a) return {a[1] / l, a[2] / l, a[3] / l} end
local function cross(a, b)
  return {a[2] * b[3] - a[3] * b[2], a[3] * b[1] - a[1] * b[3], a[1] * b[2] - a[2] * b[1]}
end
local function lerp3(a, b, w)
  return {a[1] + w * (b[1] - a[1]), a[2] + w * (b[2] - a[2]), a[3] + w * (b[3] - a[3])}
end

-- Angle in degrees between two vectors, accurate for small angles too.
local function angle(a, b) return deg(math.atan(len(cross(a, b)), dot(a, b))) end

local function view(cam) return unit(sub(cam.target, cam.eye)) end

-- DESIGN.md's look-at up: u = r x f with r = normalize(f x up).
local function true_up(cam)
  local f = view(cam)
  local r = unit(cross(f, cam.up))
  return cross(r, f)
end

local function is_finite(x) return x == x and abs(x) ~= math.huge end

local function camera_finite(cam)
  for _, v in ipairs{cam.eye, cam.target, cam.up} do
    for i = 1, 3 do
      if not is_finite(v[i]) then return false end
    end
  end
  return is_finite(cam.fov or cam.ortho_height)
end

local function expect_error(fn, pattern, what)
  local ok, err = pcall(fn)
  expect(not ok, "%s: no error raised", what)
  err = tostring(err)
  expect(err:find(pattern, 1, true), "%s: message %q lacks %q", what, err, pattern)
  return err
end

---------------------------------------------------------------------------
-- Orbit

test("orbit frame count", function()
  for _, n in ipairs{1, 2, 12, 360} do
    local cams = path.orbit{frames = n, radius = 5, target = {0, 0, 0}}
    expect(#cams == n, "frames=%d gave %d cameras", n, #cams)
  end
end)

test("orbit eyes at radius and elevation", function()
  local target = {10, -3, 7}
  local cams = path.orbit{frames = 24, radius = 42.5, elevation = 30, target = target}
  for i, c in ipairs(cams) do
    local d = sub(c.eye, target)
    near(len(d), 42.5, 1e-9, "distance of frame " .. i)
    near(deg(math.asin(d[3] / len(d))), 30, 1e-9, "elevation of frame " .. i)
    near(dist(c.target, target), 0, 0, "target of frame " .. i)
    near(angle(view(c), {-d[1], -d[2], -d[3]}), 0, 1e-9, "frame looks at target " .. i)
  end
end)

test("orbit azimuths evenly spaced and looping", function()
  local n = 7
  local cams = path.orbit{frames = n, radius = 3, elevation = -20, target = {1, 2, 3}, start = 15}
  for i = 1, n do
    local a = sub(cams[i].eye, {1, 2, 3})
    local b = sub(cams[i % n + 1].eye, {1, 2, 3}) -- frame n wraps to frame 1
    local step = deg(math.atan(b[2], b[1]) - math.atan(a[2], a[1])) % 360
    near(step, 360 / n, 1e-9, "azimuth step after frame " .. i)
  end
end)

test("orbit first frame azimuth is start (0 is +x for z-up)", function()
  for _, start in ipairs{0, 30, -90, 400} do
    local c = path.orbit{frames = 5, radius = 2, target = {0, 0, 0}, start = start}[1]
    local az = deg(math.atan(c.eye[2], c.eye[1]))
    near((az - start + 180) % 360 - 180, 0, 1e-9, "azimuth for start " .. start)
  end
end)

test("orbit around a y up", function()
  local up = {0, 2, 0}
  local cams = path.orbit{frames = 8, radius = 4, elevation = 45, target = {0, 0, 0}, up = up}
  local prev
  for i, c in ipairs(cams) do
    near(len(c.eye), 4, 1e-9, "distance of frame " .. i)
    near(deg(math.asin(c.eye[2] / 4)), 45, 1e-9, "elevation of frame " .. i)
    expect(c.up[1] == 0 and c.up[2] == 2 and c.up[3] == 0, "up of frame %d changed", i)
    local horizontal = {c.eye[1], 0, c.eye[3]}
    if prev then near(angle(prev, horizontal), 45, 1e-9, "azimuth step at frame " .. i) end
    prev = horizontal
  end
end)

test("orbit projection defaults and ortho_height", function()
  local c = path.orbit{frames = 1, radius = 1, target = {0, 0, 0}}[1]
  expect(c.fov == 30 and c.ortho_height == nil, "default fov is %s", tostring(c.fov))
  c = path.orbit{frames = 1, radius = 1, target = {0, 0, 0}, ortho_height = 12}[1]
  expect(c.ortho_height == 12 and c.fov == nil, "ortho camera has fov %s", tostring(c.fov))
end)

test("orbit cameras share no tables", function()
  local target = {0, 0, 0}
  local cams = path.orbit{frames = 2, radius = 1, target = target}
  expect(cams[1].target ~= cams[2].target and cams[1].target ~= target, "target tables shared")
  expect(cams[1].up ~= cams[2].up, "up tables shared")
end)

test("orbit misuse is an error", function()
  local base = {frames = 4, radius = 1, target = {0, 0, 0}}
  local function with(field, value)
    local o = {}
    for k, v in pairs(base) do o[k] = v end
    o[field] = value
    return function() path.orbit(o) end
  end
  expect_error(with("frames", 0), "path.orbit: frames", "frames = 0")
  expect_error(with("frames", 2.5), "path.orbit: frames", "frames = 2.5")
  expect_error(with("frames", "4"), "path.orbit: frames", "frames as a string")
  expect_error(with("radius", -1), "path.orbit: radius", "negative radius")
  expect_error(with("elevation", 90), "path.orbit: elevation", "elevation 90")
  expect_error(with("target", {0, "y", 0}), "target[2]", "string component")
  expect_error(with("up", {0, 0, 0}), "up is the zero vector", "zero up")
  expect_error(with("fov", 180), "fov", "fov 180")
  expect_error(function() path.orbit{frames = 4, radius = 1, target = {0, 0, 0}, fov = 40, ortho_height = 2} end,
               "path.orbit: sets both fov and ortho_height", "fov and ortho_height")
  expect_error(with("elevaton", 10), "path.orbit: unknown option 'elevaton'", "typo")
end)

---------------------------------------------------------------------------
-- Keyframes

-- Four keys not in one plane, unevenly spaced, each looking somewhere else.
local KEYS = {
  {eye = {0, 0, 0}, target = {0, 10, 0}, up = {0, 0, 1}, fov = 30},
  {eye = {10, 2, 1}, target = {10, 2, -5}, up = {0, 1, 0}, fov = 50},
  {eye = {14, 12, 6}, target = {0, 0, 0}, up = {0, 0, 1}, fov = 20},
  {eye = {3, 20, -4}, target = {3, 25, -4}, up = {1, 0, 1}, fov = 70},
}

test("keyframes pass through each key eye at its key time", function()
  local p = path.keyframes(KEYS)
  near(p:key_time(1), 0, 0, "first key time")
  near(p:key_time(#KEYS), 1, 0, "last key time")
  for i, k in ipairs(KEYS) do
    local c = p:at(p:key_time(i))
    near(dist(c.eye, k.eye), 0, 1e-9, "eye at key " .. i)
    if i > 1 then expect(p:key_time(i) > p:key_time(i - 1), "key times not increasing at %d", i) end
  end
end)

test("key times are arc-length fractions", function()
  local p = path.keyframes(KEYS)
  local n, total, prev = 20000, 0, p:at(0).eye
  local at_key, key = {}, 2
  for i = 1, n do
    local t = i / n
    local e = p:at(t).eye
    total = total + dist(prev, e)
    prev = e
    -- Keys fall between samples; the chord across one is off by < 1 step.
    while key <= #KEYS and p:key_time(key) <= t do
      at_key[key] = total
      key = key + 1
    end
  end
  near(p:length(), total, 1e-6 * total, "total length")
  for i = 2, #KEYS do
    near(p:key_time(i), at_key[i] / total, 2 / n, "arc fraction of key " .. i)
  end
end)

test("keyframes move at constant speed", function()
  local cams = path.keyframes(KEYS):sample(200)
  expect(#cams == 200, "sample(200) gave %d", #cams)
  local lo, hi, sum = math.huge, 0, 0
  for i = 2, #cams do
    local d = dist(cams[i].eye, cams[i - 1].eye)
    lo, hi, sum = math.min(lo, d), math.max(hi, d), sum + d
  end
  local mean = sum / (#cams - 1)
  expect((hi - lo) / mean < 0.01, "step lengths from %g to %g (mean %g)", lo, hi, mean)
end)

test("keyframes position is C1 across keys", function()
  local p = path.keyframes(KEYS)
  local h = 1e-5
  for i = 2, #KEYS - 1 do
    local t = p:key_time(i)
    local before = sub(p:at(t).eye, p:at(t - h).eye)
    local after = sub(p:at(t + h).eye, p:at(t).eye)
    local a = angle(before, after)
    expect(a < 1, "direction turns %.4g degrees at key %d", a, i)
    near(len(after) / len(before), 1, 0.01, "speed across key " .. i)
  end
end)

test("keyframes orientation at keys", function()
  local p = path.keyframes(KEYS)
  for i, k in ipairs(KEYS) do
    local c = p:at(p:key_time(i))
    local want = unit(sub(k.target, k.eye))
    near(dist(view(c), want), 0, 1e-6, "view direction at key " .. i)
    near(dist(true_up(c), true_up(k)), 0, 1e-6, "up at key " .. i)
    near(dist(c.target, k.target), 0, 1e-9, "target at key " .. i)
    near(c.fov, k.fov, 1e-9, "fov at key " .. i)
  end
end)

test("slerp midpoint of a 90 degree turn is 45 degrees from both", function()
  local p = path.keyframes{
    {eye = {0, 0, 0}, target = {5, 0, 0}},
    {eye = {10, 0, 0}, target = {10, 5, 0}},
  }
  local c = p:at(0.5)
  near(angle(view(c), {1, 0, 0}), 45, 1e-9, "angle to key 1")
  near(angle(view(c), {0, 1, 0}), 45, 1e-9, "angle to key 2")
  near(angle(true_up(c), {0, 0, 1}), 0, 1e-9, "up stays z")
  near(dist(c.target, c.eye), 5, 1e-9, "distance to target")
end)

test("slerp takes the shorter way", function()
  -- 170 degrees apart: the short arc passes 85 degrees from each key.
  local a = rad(170)
  local p = path.keyframes{
    {eye = {0, 0, 0}, target = {1, 0, 0}},
    {eye = {0, 1, 0}, target = {math.cos(a), 1 + math.sin(a), 0}},
  }
  local c = p:at(0.5)
  near(angle(view(c), {1, 0, 0}), 85, 1e-9, "angle to key 1")
end)

test("fov midpoint is log-linear in tan(fov/2)", function()
  local p = path.keyframes{
    {eye = {0, 0, 0}, target = {1, 0, 0}, fov = 20},
    {eye = {1, 0, 0}, target = {2, 0, 0}, fov = 80},
  }
  local want = 2 * deg(math.atan(sqrt(math.tan(rad(10)) * math.tan(rad(40)))))
  near(p:at(0.5).fov, want, 1e-9, "fov at t = 0.5")
  expect(abs(want - 40) > 1 and abs(want - 50) > 1, "test cannot tell the rules apart")
  near(p:at(0).fov, 20, 1e-9, "fov at t = 0")
  near(p:at(1).fov, 80, 1e-9, "fov at t = 1")
end)

test("ortho_height midpoint is log-linear", function()
  local p = path.keyframes{
    {eye = {0, 0, 0}, target = {1, 0, 0}, ortho_height = 1},
    {eye = {1, 0, 0}, target = {2, 0, 0}, ortho_height = 4},
    {eye = {2, 0, 0}, target = {3, 0, 0}}, -- holds the previous height
  }
  local c = p:at(p:key_time(2) / 2)
  near(c.ortho_height, 2, 1e-9, "ortho_height halfway to key 2")
  expect(c.fov == nil, "an orthographic path produced fov")
  near(p:at(0.75).ortho_height, 4, 1e-9, "held ortho_height")
end)

test("two keys: a straight line at constant speed", function()
  local a, b = {1, 2, 3}, {-4, 8, 0}
  local p = path.keyframes{{eye = a, target = {0, 0, 0}}, {eye = b, target = {0, 0, 0}}}
  for _, t in ipairs{0, 0.1, 0.25, 0.5, 0.9, 1} do
    local c = p:at(t)
    expect(camera_finite(c), "NaN at t = %g", t)
    near(dist(c.eye, lerp3(a, b, t)), 0, 1e-9, "eye at t = " .. t)
  end
  near(p:length(), dist(a, b), 1e-9, "length")
end)

test("duplicate consecutive eyes give no NaN", function()
  local keys = {
    {eye = {0, 0, 0}, target = {1, 0, 0}},
    {eye = {5, 0, 0}, target = {6, 0, 0}},
    {eye = {5, 0, 0}, target = {5, 1, 0}}, -- turns in place
    {eye = {5, 5, 0}, target = {5, 6, 0}},
  }
  local p = path.keyframes(keys)
  for i, c in ipairs(p:sample(101)) do expect(camera_finite(c), "sample %d not finite", i) end
  near(p:key_time(2), p:key_time(3), 0, "zero-length step takes no time")
  near(dist(p:at(p:key_time(3)).eye, {5, 0, 0}), 0, 1e-9, "eye at the duplicate")
  near(dist(view(p:at(p:key_time(3))), {0, 1, 0}), 0, 1e-6, "later key wins at a shared time")
end)

test("all eyes equal: turning in place", function()
  local p = path.keyframes{
    {eye = {1, 1, 1}, target = {2, 1, 1}, fov = 20},
    {eye = {1, 1, 1}, target = {1, 2, 1}, fov = 80},
  }
  expect(p:length() == 0, "length %g", p:length())
  for i, c in ipairs(p:sample(11)) do expect(camera_finite(c), "sample %d not finite", i) end
  near(angle(view(p:at(0.5)), {1, 0, 0}), 45, 1e-9, "turn halfway")
end)

test("t is clamped to [0, 1]", function()
  local p = path.keyframes(KEYS)
  near(dist(p:at(-3).eye, KEYS[1].eye), 0, 1e-9, "t < 0")
  near(dist(p:at(7).eye, KEYS[#KEYS].eye), 0, 1e-9, "t > 1")
  near(dist(p:at(math.huge).eye, KEYS[#KEYS].eye), 0, 1e-9, "t = inf")
  near(p:at(1).fov, 70, 1e-9, "fov at t = 1")
end)

test("sample endpoints", function()
  local p = path.keyframes(KEYS)
  local cams = p:sample(3)
  expect(#cams == 3, "sample(3) gave %d", #cams)
  near(dist(cams[1].eye, KEYS[1].eye), 0, 1e-9, "first sample")
  near(dist(cams[3].eye, KEYS[4].eye), 0, 1e-9, "last sample")
  expect(#p:sample(1) == 1, "sample(1)")
  expect_error(function() p:sample(0) end, "path:sample", "sample(0)")
  expect_error(function() p:at("x") end, "path:at", "at('x')")
end)

test("keyframes misuse names the key", function()
  local good = {eye = {0, 0, 0}, target = {1, 0, 0}}
  local function third(bad)
    return function()
      path.keyframes{good, {eye = {1, 1, 0}, target = {2, 1, 0}}, bad}
    end
  end
  local cases = {
    {"no eye", {target = {1, 0, 0}}, "has no eye"},
    {"no target", {eye = {3, 0, 0}}, "has no target"},
    {"string component", {eye = {3, "y", 0}, target = {1, 0, 0}}, "eye[2] must be a number"},
    {"NaN component", {eye = {3, 0, 0 / 0}, target = {1, 0, 0}}, "eye[3] must be finite"},
    {"short vector", {eye = {3, 0}, target = {1, 0, 0}}, "eye[3] must be a number"},
    {"zero up", {eye = {3, 0, 0}, target = {4, 0, 0}, up = {0, 0, 0}}, "up is the zero vector"},
    {"up parallel", {eye = {3, 0, 0}, target = {3, 0, 5}}, "up is parallel to the view direction"},
    {"eye is target", {eye = {3, 0, 0}, target = {3, 0, 0}}, "target equals eye"},
    {"bad fov", {eye = {3, 0, 0}, target = {4, 0, 0}, fov = 0}, "fov must be in (0, 180)"},
    {"mixed projection", {eye = {3, 0, 0}, target = {4, 0, 0}, ortho_height = 2}, "sets ortho_height but key 1 is perspective"},
    {"not a table", 42, "expected a table"},
    {"unknown option", {eye = {3, 0, 0}, target = {4, 0, 0}, position = {0, 0, 0}}, "unknown option 'position'"},
  }
  for _, case in ipairs(cases) do
    local err = expect_error(third(case[2]), "path.keyframes: key 3: " .. case[3], case[1])
    -- Level 2: the position is the caller's line in this file, not the module.
    expect(err:find("test_path.lua:", 1, true), "%s: %q does not point at the caller", case[1], err)
  end
end)

test("keyframes misuse of the list", function()
  local k = {eye = {0, 0, 0}, target = {1, 0, 0}}
  expect_error(function() path.keyframes{} end, "needs at least 2 keys (got 0)", "no keys")
  expect_error(function() path.keyframes{k} end, "needs at least 2 keys (got 1)", "one key")
  expect_error(function() path.keyframes{k, k, speed = "fast"} end, "speed must be", "bad speed")
  expect_error(function() path.keyframes(k) end, "path.keyframes: unknown option '", "a key, not a list")
  expect_error(function() path.keyframes("keys") end, "expected a table", "not a table")
end)

harness.finish()
