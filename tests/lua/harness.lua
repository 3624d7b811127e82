-- The harness of tests/lua/test_*.lua: each test prints "ok NAME" or
-- "FAIL NAME: why", and finish() prints "N passed, N failed" and exits non-zero
-- on a failure. A test file finds this module beside itself:
--   package.path = lodcast.files.dirname(arg[0]) .. "/?.lua;" .. package.path

local format = string.format

local harness = {passed = 0, failed = 0}

function harness.test(name, fn)
  local ok, err = pcall(fn)
  if ok then
    harness.passed = harness.passed + 1
    print("ok " .. name)
  else
    harness.failed = harness.failed + 1
    print(format("FAIL %s: %s", name, tostring(err)))
  end
end

function harness.expect(cond, fmt, ...)
  if not cond then error(format(fmt, ...), 2) end
end

-- fn must raise an error whose message contains every string in `wants`.
function harness.expect_error(fn, wants, what)
  local ok, err = pcall(fn)
  harness.expect(not ok, "%s: no error raised", what)
  err = tostring(err)
  for _, want in ipairs(type(wants) == "table" and wants or {wants}) do
    harness.expect(err:find(want, 1, true), "%s: message %q lacks %q", what, err, want)
  end
  return err
end

-- The test volumes: $LODCAST_TEST_DATA, else tests/data.
harness.data = os.getenv("LODCAST_TEST_DATA") or "tests/data"

-- A scratch folder NAME under $LODCAST_TMP (else a new temporary one), created.
function harness.scratch(name)
  local base = os.getenv("LODCAST_TMP")
  if not base then
    base = os.tmpname()
    os.remove(base)
  end
  local dir = base .. "/" .. name
  lodcast.files.mkdir(dir)
  return dir
end

-- The whole content of a file (an error when it cannot be read).
function harness.read_file(file)
  local f = assert(io.open(file, "rb"))
  local data = f:read("a")
  f:close()
  return data
end

function harness.finish()
  print(format("%d passed, %d failed", harness.passed, harness.failed))
  os.exit(harness.failed == 0)
end

return harness
