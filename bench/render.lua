-- bench/render.lua — wrk script: POST /v1/render with a style file as the body, counting
-- statuses across threads, and one machine-readable RESULT line at the end.
-- usage: wrk ... -s bench/render.lua URL -- STYLE.json [unique]
-- With "unique", each request gets its own "time" (no keyframes: same pixels) so that
-- the daemon's response cache never answers it.
local threads = {}

function setup(thread)
   table.insert(threads, thread)
end

function init(args)
   local f = assert(io.open(args[1], "rb"))
   local text = f:read("*a")
   f:close()
   unique = args[2] == "unique"
   template = text
   wrk.method = "POST"
   wrk.path = "/v1/render"
   wrk.headers["Content-Type"] = "application/json"
   wrk.body = text
   n2xx, n503, n5xx, nother, seq = 0, 0, 0, 0, 0
   tid = math.random(1, 1000000)
end

function request()
   if unique then
      seq = seq + 1
      -- a top-level "time" inserted after the opening brace
      local body = string.gsub(template, "^%s*{", string.format('{"time": %d.%06d, ', seq, tid), 1)
      return wrk.format(nil, nil, nil, body)
   end
   return wrk.format()
end

function response(status, headers, body)
   if status >= 200 and status < 300 then n2xx = n2xx + 1
   elseif status == 503 then n503 = n503 + 1
   elseif status >= 500 then n5xx = n5xx + 1
   else nother = nother + 1 end
end

function done(summary, latency, requests)
   local ok, s503, s5xx, other = 0, 0, 0, 0
   for _, t in ipairs(threads) do
      ok = ok + t:get("n2xx")
      s503 = s503 + t:get("n503")
      s5xx = s5xx + t:get("n5xx")
      other = other + t:get("nother")
   end
   local secs = summary.duration / 1e6
   local e = summary.errors
   io.write(string.format(
      "RESULT requests=%d seconds=%.3f ok_per_s=%.2f p50_ms=%.2f p90_ms=%.2f p99_ms=%.2f max_ms=%.2f " ..
      "ok=%d s503=%d s5xx=%d other=%d err_connect=%d err_read=%d err_write=%d err_timeout=%d\n",
      summary.requests, secs, ok / secs, latency:percentile(50) / 1000, latency:percentile(90) / 1000,
      latency:percentile(99) / 1000, latency.max / 1000, ok, s503, s5xx, other,
      e.connect, e.read, e.write, e.timeout))
end
