-- lodcast.path: camera paths for animations, as lists of plain camera tables
--   {eye = {x, y, z}, target = {x, y, z}, up = {x, y, z}, fov = DEGREES}
-- or the same with ortho_height = H (world units) instead of fov. The
-- conventions are DESIGN.md's: f = normalize(target - eye), r = normalize(f x up),
-- u = r x f; fov is the vertical field of view in degrees.
--
--   path.orbit{frames=, radius=, target=, elevation=0, up={0,0,1}, start=0,
--              fov=30 | ortho_height=}           -> list of `frames` cameras
--   path.keyframes{key, key, ..., speed="constant"} -> path object p
--   p:at(t)  p:sample(n)  p:key_time(i)  p:length()
--
-- Pure Lua 5.4 but for lodcast.check_options. Misuse raises an error that
-- names the function, and for keyframes the key.

local lodcast = require "lodcast"

local path = {}

local format = string.format
local sqrt, sin, cos, acos, atan, exp, log, tan =
  math.sqrt, math.sin, math.cos, math.acos, math.atan, math.exp, math.log, math.tan
local rad, deg, abs, huge = math.rad, math.deg, math.abs, math.huge

-- Same threshold as lc_camera_basis in src/camera.c, so every camera this
-- module accepts is one the renderer accepts.
local PARALLEL_EPS = 1e-9

---------------------------------------------------------------------------
-- 3-vectors as {x, y, z}; every operation returns a new table.

local function add(a, b) return {a[1] + b[1], a[2] + b[2], a[3] + b[3]} end
local function sub(a, b) return {a[1] - b[1], a[2] - b[2], a[3] - b[3]} end
local function scale(a, s) return {a[1] * s, a[2] * s, a[3] * s} end
local function dot(a, b) return a[1] * b[1] + a[2] * b[2] + a[3] * b[3] end
local function length(a) return sqrt(dot(a, a)) end
local function normalize(a) return scale(a, 1 / length(a)) end
local function copy(a) return {a[1], a[2], a[3]} end

local function cross(a, b)
  return {a[2] * b[3] - a[3] * b[2], a[3] * b[1] - a[1] * b[3], a[1] * b[2] - a[2] * b[1]}
end

local function equal(a, b) return a[1] == b[1] and a[2] == b[2] and a[3] == b[3] end

---------------------------------------------------------------------------
-- Argument checks. Each returns the value, or nil and a message that the
-- public function prefixes and raises at its caller's level.

local function is_finite(x) return x == x and x ~= huge and x ~= -huge end

-- v as an integer if it is a number with an integral value (3 or 3.0), else
-- nil. math.tointeger alone would also take the string "3".
local function to_count(v)
  return type(v) == "number" and math.tointeger(v) or nil
end

local function check_number(v, name, default)
  if v == nil and default ~= nil then return default end
  if type(v) ~= "number" then return nil, format("%s must be a number (got %s)", name, type(v)) end
  if not is_finite(v) then return nil, format("%s must be finite (got %s)", name, tostring(v)) end
  return v
end

-- Components become floats: integer products in cross() would wrap around.
local function check_vec(v, name, default)
  if v == nil and default ~= nil then return copy(default) end
  if type(v) ~= "table" then return nil, format("%s must be {x, y, z} (got %s)", name, type(v)) end
  local out = {}
  for i = 1, 3 do
    local c, err = check_number(v[i], format("%s[%d]", name, i))
    if not c then return nil, err end
    out[i] = c + 0.0
  end
  if v[4] ~= nil then return nil, format("%s must have exactly 3 components", name) end
  return out
end

-- The projection of t: ("fov", degrees) or ("ortho_height", h); the defaults
-- when t sets neither; nil and a message when it is invalid.
local function read_zoom(t, default_kind, default_value)
  if t.fov ~= nil and t.ortho_height ~= nil then return nil, "sets both fov and ortho_height" end
  if t.fov ~= nil then
    local fov, err = check_number(t.fov, "fov")
    if not fov then return nil, err end
    if not (fov > 0 and fov < 180) then return nil, format("fov must be in (0, 180) degrees (got %g)", fov) end
    return "fov", fov
  end
  if t.ortho_height ~= nil then
    local h, err = check_number(t.ortho_height, "ortho_height")
    if not h then return nil, err end
    if not (h > 0) then return nil, format("ortho_height must be positive (got %g)", h) end
    return "ortho_height", h
  end
  return default_kind, default_value
end

-- The look-at basis f, r, u of DESIGN.md, or nil and why it does not exist.
local function look_frame(eye, target, up)
  local to_target = sub(target, eye)
  if length(to_target) == 0 then return nil, "target equals eye (no view direction)" end
  local up_len = length(up)
  if up_len == 0 then return nil, "up is the zero vector" end
  local f = normalize(to_target)
  local side = cross(f, up)
  if length(side) < PARALLEL_EPS * up_len then return nil, "up is parallel to the view direction" end
  local r = normalize(side)
  return f, r, cross(r, f)
end

local function make_camera(eye, target, up, zoom_kind, zoom_value)
  return {eye = eye, target = target, up = up, [zoom_kind] = zoom_value}
end

---------------------------------------------------------------------------
-- Orbit

local ORBIT_OPTIONS = {"frames", "radius", "elevation", "target", "up", "start", "fov", "ortho_height"}

local function read_orbit(opts)
  local o, err = {}, nil
  o.frames = to_count(opts.frames)
  if not o.frames or o.frames < 1 then
    return nil, format("frames must be a positive integer (got %s)", tostring(opts.frames))
  end
  o.radius, err = check_number(opts.radius, "radius")
  if not o.radius then return nil, err end
  if not (o.radius > 0) then return nil, format("radius must be positive (got %g)", o.radius) end
  o.elevation, err = check_number(opts.elevation, "elevation", 0)
  if not o.elevation then return nil, err end
  -- At +-90 degrees the view is parallel to up and look-at has no basis.
  if not (abs(o.elevation) < 90) or cos(rad(o.elevation)) < PARALLEL_EPS then
    return nil, format("elevation must be between -90 and 90 degrees, exclusive (got %g)", o.elevation)
  end
  o.start, err = check_number(opts.start, "start", 0)
  if not o.start then return nil, err end
  o.target, err = check_vec(opts.target, "target")
  if not o.target then return nil, err end
  o.up, err = check_vec(opts.up, "up", {0.0, 0.0, 1.0})
  if not o.up then return nil, err end
  if length(o.up) == 0 then return nil, "up is the zero vector" end
  o.zoom_kind, o.zoom_value = read_zoom(opts, "fov", 30)
  if not o.zoom_kind then return nil, o.zoom_value end
  return o
end

-- Two unit vectors spanning the plane perpendicular to unit n, e2 = n x e1, so
-- azimuth grows counter-clockwise seen from the tip of up. e1 is the world axis
-- least aligned with n (x first on ties), projected: +x for z-up and y-up.
local function plane_basis(n)
  local axis, best = 1, abs(n[1])
  for i = 2, 3 do
    if abs(n[i]) < best then axis, best = i, abs(n[i]) end
  end
  local a = {0.0, 0.0, 0.0}
  a[axis] = 1.0
  local e1 = normalize(sub(a, scale(n, n[axis])))
  return e1, cross(n, e1)
end

-- Cameras evenly spaced in azimuth around opts.target; frame i has azimuth
-- start + (i-1)*360/frames degrees, so frame frames+1 would repeat frame 1 and
-- a looped animation shows no frame twice.
function path.orbit(opts)
  if type(opts) ~= "table" then error("path.orbit: expected a table of options", 2) end
  lodcast.check_options(opts, ORBIT_OPTIONS, "path.orbit", 2)
  local o, err = read_orbit(opts)
  if not o then error("path.orbit: " .. err, 2) end
  local n = normalize(o.up)
  local e1, e2 = plane_basis(n)
  local el = rad(o.elevation)
  local cameras = {}
  for i = 1, o.frames do
    -- From the index, not accumulated, so spacing has no drift.
    local az = rad(o.start + (i - 1) * 360 / o.frames)
    local horizontal = add(scale(e1, cos(az)), scale(e2, sin(az)))
    local dir = add(scale(horizontal, cos(el)), scale(n, sin(el)))
    local eye = add(o.target, scale(dir, o.radius))
    cameras[i] = make_camera(eye, copy(o.target), copy(o.up), o.zoom_kind, o.zoom_value)
  end
  return cameras
end

---------------------------------------------------------------------------
-- Position: a centripetal Catmull-Rom spline through the key eyes, written as
-- cubic Hermite segments, each p(u) = a + b u + c u^2 + d u^3 for u in [0, 1].

-- Largest j in [1, #list - 1] with list[j] <= x (1 when x < list[1]); list
-- ascending. The interval [list[j], list[j+1]] holds x.
local function find_interval(list, x)
  local lo, hi = 1, #list - 1
  while lo < hi do
    local mid = (lo + hi + 1) // 2
    if list[mid] <= x then lo = mid else hi = mid - 1 end
  end
  return lo
end

local function hermite(p0, p1, m0, m1)
  local chord = sub(p1, p0)
  return {
    a = p0,
    b = m0,
    c = sub(sub(scale(chord, 3), scale(m0, 2)), m1),
    d = add(add(scale(chord, -2), m0), m1),
  }
end

local function segment_point(s, u)
  return add(s.a, scale(add(s.b, scale(add(s.c, scale(s.d, u)), u)), u))
end

local function segment_speed(s, u)
  return length(add(s.b, scale(add(scale(s.c, 2), scale(s.d, 3 * u)), u)))
end

-- Tangent d/dt at p1 of the non-uniform Catmull-Rom spline (Barry-Goldman)
-- with knot intervals d0 = t1 - t0, d1 = t2 - t1.
local function catmull_rom_tangent(p0, p1, p2, d0, d1)
  return add(sub(scale(sub(p1, p0), 1 / d0), scale(sub(p2, p0), 1 / (d0 + d1))),
             scale(sub(p2, p1), 1 / d1))
end

-- End tangent giving zero curvature at the first or last eye ("natural" end,
-- from p''(0) = 0 or p''(1) = 0): the curve leaves the end key without the
-- S-bend a chord-direction tangent would put there.
local function natural_end(chord, other_tangent)
  return scale(sub(scale(chord, 3), other_tangent), 0.5)
end

-- Segments through the distinct nodes. Knot intervals are sqrt(chord length)
-- (centripetal): unlike uniform knots, no cusps or self-intersections appear
-- inside a segment, even where keys are unevenly spaced. The spline is C1 in
-- the knot parameter: both segments at a node use the same tangent there.
local function build_segments(nodes)
  local m, d, tangent = #nodes, {}, {}
  for i = 1, m - 1 do d[i] = sqrt(length(sub(nodes[i + 1], nodes[i]))) end
  for i = 2, m - 1 do
    tangent[i] = catmull_rom_tangent(nodes[i - 1], nodes[i], nodes[i + 1], d[i - 1], d[i])
  end
  local segments = {}
  for i = 1, m - 1 do
    local chord = sub(nodes[i + 1], nodes[i])
    -- Hermite tangents are per unit u, so the d/dt tangents scale by d[i].
    local m0 = tangent[i] and scale(tangent[i], d[i])
    local m1 = tangent[i + 1] and scale(tangent[i + 1], d[i])
    if not m0 and not m1 then
      m0, m1 = chord, chord -- two nodes: a straight line
    elseif not m0 then
      m0 = natural_end(chord, m1)
    elseif not m1 then
      m1 = natural_end(chord, m0)
    end
    segments[i] = hermite(nodes[i], nodes[i + 1], m0, m1)
  end
  return segments
end

---------------------------------------------------------------------------
-- Arc length: per segment, the cumulative length at u = j / SAMPLES. Each
-- step is integrated by 3-point Gauss-Legendre (exact for degree 5; the speed
-- is smooth, so the table is accurate to ~1e-12 of the length).

local SAMPLES = 64
local GL_X = {0.5 - sqrt(0.15), 0.5, 0.5 + sqrt(0.15)}
local GL_W = {5 / 18, 8 / 18, 5 / 18}

local function arc_between(s, u0, u1)
  local h, sum = u1 - u0, 0.0
  for q = 1, 3 do sum = sum + GL_W[q] * segment_speed(s, u0 + GL_X[q] * h) end
  return sum * h
end

local function arc_table(s)
  local cumulative = {0.0}
  for j = 1, SAMPLES do
    cumulative[j + 1] = cumulative[j] + arc_between(s, (j - 1) / SAMPLES, j / SAMPLES)
  end
  s.arc = cumulative
  return cumulative[SAMPLES + 1]
end

-- The parameter u of segment s at arc length `along` from its start: binary
-- search in the table and linear interpolation inside the step, then one
-- Newton step. Linear interpolation alone leaves the speed off by as much as
-- it varies across a step (about 1% on a sharp bend, and the error jumps at
-- table entries); Newton squares that away.
local function arc_to_u(s, along)
  local arc = s.arc
  local j = find_interval(arc, along)
  local width = arc[j + 1] - arc[j]
  if width <= 0 then return (j - 1) / SAMPLES end
  local lo, hi = (j - 1) / SAMPLES, j / SAMPLES
  local frac = math.max(0.0, math.min(1.0, (along - arc[j]) / width))
  local u = lo + frac * (hi - lo)
  local speed = segment_speed(s, u)
  if speed > 0 then
    u = u + (along - arc[j] - arc_between(s, lo, u)) / speed
  end
  -- The table ends, key eyes included, stay exact.
  return math.max(lo, math.min(hi, u))
end

---------------------------------------------------------------------------
-- Orientation: unit quaternions {w, x, y, z} of the rotation taking camera
-- axes (x right, y up, z back) to the world frame (r, u, -f).

local function quat_from_frame(r, u, f)
  local b = scale(f, -1)
  local m00, m01, m02 = r[1], u[1], b[1]
  local m10, m11, m12 = r[2], u[2], b[2]
  local m20, m21, m22 = r[3], u[3], b[3]
  local trace = m00 + m11 + m22
  -- Shepperd's method: divide by the largest of the four candidates.
  if trace > 0 then
    local s = 2 * sqrt(trace + 1)
    return {s / 4, (m21 - m12) / s, (m02 - m20) / s, (m10 - m01) / s}
  elseif m00 > m11 and m00 > m22 then
    local s = 2 * sqrt(1 + m00 - m11 - m22)
    return {(m21 - m12) / s, s / 4, (m01 + m10) / s, (m02 + m20) / s}
  elseif m11 > m22 then
    local s = 2 * sqrt(1 + m11 - m00 - m22)
    return {(m02 - m20) / s, (m01 + m10) / s, s / 4, (m12 + m21) / s}
  else
    local s = 2 * sqrt(1 + m22 - m00 - m11)
    return {(m10 - m01) / s, (m02 + m20) / s, (m12 + m21) / s, s / 4}
  end
end

-- The view direction f and up u of unit quaternion q.
local function quat_view(q)
  local w, x, y, z = q[1], q[2], q[3], q[4]
  local up = {2 * (x * y - w * z), 1 - 2 * (x * x + z * z), 2 * (y * z + w * x)}
  local back = {2 * (x * z + w * y), 2 * (y * z - w * x), 1 - 2 * (x * x + y * y)}
  return scale(back, -1), up
end

local function quat_scaled_sum(a, sa, b, sb)
  local q = {a[1] * sa + b[1] * sb, a[2] * sa + b[2] * sb, a[3] * sa + b[3] * sb, a[4] * sa + b[4] * sb}
  local n = sqrt(q[1] * q[1] + q[2] * q[2] + q[3] * q[3] + q[4] * q[4])
  return {q[1] / n, q[2] / n, q[3] / n, q[4] / n}
end

-- Spherical interpolation along the shorter arc (q and -q are the same
-- rotation; the sign with the positive dot product is the short way).
local function slerp(a, b, w)
  local cosine = a[1] * b[1] + a[2] * b[2] + a[3] * b[3] + a[4] * b[4]
  local sign = 1
  if cosine < 0 then cosine, sign = -cosine, -1 end
  if cosine > 0.9995 then
    -- Nearly equal: sin(theta) ~ 0 would lose precision; lerp is as good here.
    return quat_scaled_sum(a, 1 - w, b, sign * w)
  end
  local theta = acos(cosine)
  local s = sin(theta)
  return quat_scaled_sum(a, sin((1 - w) * theta) / s, b, sign * sin(w * theta) / s)
end

---------------------------------------------------------------------------
-- Zoom is interpolated log-linearly, so it changes by the same factor in
-- equal times (1x to 2x takes as long as 2x to 4x). For perspective the
-- interpolated quantity is log(tan(fov/2)), not log(fov): tan(fov/2) is the
-- image half-height at unit distance (magnification is its inverse), so this
-- is a uniform optical zoom that matches orthographic exactly (h = 2 d
-- tan(fov/2)); log(fov) drifts from it as fov grows.

local ZOOM = {
  fov = {
    encode = function(fov) return log(tan(rad(fov) / 2)) end,
    decode = function(z) return 2 * deg(atan(exp(z))) end,
  },
  ortho_height = {encode = log, decode = exp},
}

local function lerp(a, b, w) return (1 - w) * a + w * b end

---------------------------------------------------------------------------
-- Keyframes

local KEY_OPTIONS = {"eye", "target", "up", "fov", "ortho_height"}
local PATH_OPTIONS = {"speed", sequence = true}

-- A checked copy of key i: eye, the quaternion of its view, its distance to
-- target and its zoom. `first` is key 1's checked copy (nil for key 1 itself),
-- whose projection every key must share; `prev` supplies the default zoom.
local function read_key(key, first, prev)
  if type(key) ~= "table" then return nil, format("expected a table (got %s)", type(key)) end
  if key.eye == nil then return nil, "has no eye" end
  if key.target == nil then return nil, "has no target" end
  local k, target, up, err = {}, nil, nil, nil
  k.eye, err = check_vec(key.eye, "eye")
  if not k.eye then return nil, err end
  target, err = check_vec(key.target, "target")
  if not target then return nil, err end
  up, err = check_vec(key.up, "up", {0.0, 0.0, 1.0})
  if not up then return nil, err end
  local f, r, u = look_frame(k.eye, target, up)
  if not f then return nil, r end
  k.quat = quat_from_frame(r, u, f)
  k.distance = length(sub(target, k.eye))
  k.zoom_kind, k.zoom_value = read_zoom(key, prev and prev.zoom_kind or "fov", prev and prev.zoom_value or 30)
  if not k.zoom_kind then return nil, k.zoom_value end
  if first and k.zoom_kind ~= first.zoom_kind then
    return nil, format("sets %s but key 1 is %s (a path keeps one projection)",
                       k.zoom_kind, first.zoom_kind == "fov" and "perspective" or "orthographic")
  end
  return k
end

local function read_keys(keys)
  local n = #keys
  if n < 2 then return nil, format("needs at least 2 keys (got %d)", n) end
  local speed = keys.speed == nil and "constant" or keys.speed
  if speed ~= "constant" then
    return nil, format("speed must be \"constant\" (got %s)", tostring(keys.speed))
  end
  local list = {}
  for i = 1, n do
    local k, key_err = read_key(keys[i], list[1], list[i - 1])
    if not k then return nil, format("key %d: %s", i, key_err) end
    list[i] = k
  end
  return list
end

-- Consecutive keys with the same eye share one spline node: a zero-length
-- segment would have a zero knot interval. node_of[i] is key i's node.
local function spline_nodes(keys)
  local nodes, node_of = {keys[1].eye}, {1}
  for i = 2, #keys do
    if not equal(keys[i].eye, nodes[#nodes]) then nodes[#nodes + 1] = keys[i].eye end
    node_of[i] = #nodes
  end
  return nodes, node_of
end

local Path = {}
Path.__index = Path

-- A path through the key cameras. Key i is reached at t = p:key_time(i), its
-- arc-length fraction; a zero-length step between keys takes no time, so the
-- view turns from one to the next at once there. If every eye is the same the
-- keys are spread evenly in t instead (a camera turning or zooming in place).
function path.keyframes(keys)
  if type(keys) ~= "table" then error("path.keyframes: expected a table of keys", 2) end
  lodcast.check_options(keys, PATH_OPTIONS, "path.keyframes", 2)
  for i = 1, #keys do
    local key = keys[i]
    if type(key) == "table" then lodcast.check_options(key, KEY_OPTIONS, "path.keyframes: key " .. i, 2) end
  end
  local list, err = read_keys(keys)
  if not list then error("path.keyframes: " .. err, 2) end
  local nodes, node_of = spline_nodes(list)
  local p = setmetatable({nodes = nodes, starts = {0.0}, total = 0.0}, Path)
  if #nodes > 1 then p.segments = build_segments(nodes) end
  for i, s in ipairs(p.segments or {}) do
    p.total = p.total + arc_table(s)
    p.starts[i + 1] = p.total
  end
  p.times, p.quats, p.distances, p.zooms = {}, {}, {}, {}
  local codec = ZOOM[list[1].zoom_kind]
  for i, k in ipairs(list) do
    p.times[i] = p.total > 0 and p.starts[node_of[i]] / p.total or (i - 1) / (#list - 1)
    p.quats[i], p.distances[i], p.zooms[i] = k.quat, k.distance, codec.encode(k.zoom_value)
  end
  p.zoom_kind, p.codec = list[1].zoom_kind, codec
  return p
end

-- The eye of path p at arc-length fraction t.
local function eye_at(p, t)
  if not p.segments then return copy(p.nodes[1]) end
  local along = t * p.total
  local i = find_interval(p.starts, along)
  local s = p.segments[i]
  return segment_point(s, arc_to_u(s, along - p.starts[i]))
end

-- The camera at t in [0, 1] (clamped). Orientation, distance to target and
-- zoom are interpolated between the keys around t, by t's fraction of the way
-- from one key time to the next (the later key wins where two share a time).
function Path:at(t)
  if type(t) ~= "number" or t ~= t then error(format("path:at: t must be a number (got %s)", tostring(t)), 2) end
  t = math.max(0.0, math.min(1.0, t + 0.0))
  local times = self.times
  local i = find_interval(times, t)
  local span = times[i + 1] - times[i]
  local w = span > 0 and math.min(1.0, (t - times[i]) / span) or 1.0
  local eye = eye_at(self, t)
  local f, up = quat_view(slerp(self.quats[i], self.quats[i + 1], w))
  local distance = lerp(self.distances[i], self.distances[i + 1], w)
  local zoom = self.codec.decode(lerp(self.zooms[i], self.zooms[i + 1], w))
  return make_camera(eye, add(eye, scale(f, distance)), up, self.zoom_kind, zoom)
end

-- n cameras at t = (i-1)/(n-1), i = 1..n: the first and last keys included.
-- n = 1 gives the first key's camera.
function Path:sample(n)
  local count = to_count(n)
  if not count or count < 1 then
    error(format("path:sample: n must be a positive integer (got %s)", tostring(n)), 2)
  end
  local cameras = {}
  for i = 1, count do cameras[i] = self:at(count == 1 and 0.0 or (i - 1) / (count - 1)) end
  return cameras
end

-- The t at which the path passes key i.
function Path:key_time(i)
  local t = self.times[to_count(i) or 0]
  if not t then error(format("path:key_time: no key %s", tostring(i)), 2) end
  return t
end

-- Total length of the eye's path in world units.
function Path:length()
  return self.total
end

return path
