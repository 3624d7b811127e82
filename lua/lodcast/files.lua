-- File helpers for scripts: shell quoting, existence, folders, and a volume
-- that is preprocessed into its brick file on first use.
--
--   local files = require "lodcast.files"   -- or lodcast.files
--   local vol = files.prepped("data/ct.mha", "out/ct.lcv")

local files = {}

function files.shell_quote(s)
  return "'" .. tostring(s):gsub("'", "'\\''") .. "'"
end

function files.exists(path)
  local f = io.open(path, "rb")
  if f then f:close() end
  return f ~= nil
end

-- The folder part of a path ("." when it has none).
function files.dirname(path)
  return path:match("^(.*)/[^/]*$") or "."
end

-- Creates dir and its parents; an error when that fails.
function files.mkdir(dir)
  if not os.execute("mkdir -p " .. files.shell_quote(dir)) then error("cannot create " .. dir, 2) end
end

-- Opens the brick file `brick`, preprocessing `input` into it first when it is missing.
function files.prepped(input, brick)
  if not files.exists(brick) then
    print(string.format("preprocessing %s -> %s", input, brick))
    files.mkdir(files.dirname(brick))
    assert(lodcast.preprocess{input = input, output = brick, quiet = true})
  end
  return assert(lodcast.open(brick))
end

return files
