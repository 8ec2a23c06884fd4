// Access to a service started with a token (hopper serve --token T, or HOPPER_TOKEN): every
// /api/ request then needs "Authorization: Bearer T". The dashboard asks for the token the first
// time the service answers 401, keeps it in this browser tab's sessionStorage (gone when the tab
// closes), and sends it with every request. Without a token set, requests go as they are.
//
//   Auth.fetch(url, options)  fetch with the header; on 401 asks for the token and retries
//   Auth.link(a)              a download link that sends the header too (fetched as a blob)
'use strict';

const Auth = (() => {
  const KEY = 'hopper-token';
  let asking = null;  // the pending question: one prompt however many requests were refused

  function token() {
    try { return sessionStorage.getItem(KEY) || ''; } catch (e) { return ''; }
  }

  function withHeader(options, t) {
    if (!t) return options;
    const headers = new Headers(options.headers || {});
    headers.set('Authorization', `Bearer ${t}`);
    return { ...options, headers };
  }

  function ask(refused) {
    if (!asking) {
      asking = new Promise((resolve) => {
        // A macrotask later, so that requests refused together share the question.
        setTimeout(() => {
          const t = window.prompt((refused ? 'That token was not accepted. ' : '') +
                                  'This hopper service needs its access token ' +
                                  '(hopper serve --token, or HOPPER_TOKEN):', '');
          if (t) {
            try { sessionStorage.setItem(KEY, t.trim()); } catch (e) { /* private mode */ }
          }
          asking = null;
          resolve(t ? t.trim() : '');
        }, 0);
      });
    }
    return asking;
  }

  // Asks again after a wrong answer (three times at most); a cancelled question gives the 401.
  async function authFetch(url, options = {}) {
    let sent = token();
    let res = await fetch(url, withHeader(options, sent));
    for (let tries = 0; res.status === 401 && tries < 3; ++tries) {
      // A token given (to another request's question) since this one was sent: use it. None, or
      // the one refused: ask, or wait for the question another request is asking.
      let t = token();
      if (!t || t === sent) {
        if (t) {
          try { sessionStorage.removeItem(KEY); } catch (e) { /* private mode */ }
        }
        t = await ask(sent !== '');
      }
      if (!t) return res;
      sent = t;
      res = await fetch(url, withHeader(options, t));
    }
    return res;
  }

  // Links to a run's files: a plain navigation cannot send the header, so with a token the
  // file is fetched and saved from a blob.
  function link(a) {
    a.addEventListener('click', async (ev) => {
      if (!token()) return;
      ev.preventDefault();
      const res = await authFetch(a.href);
      if (!res.ok) return;
      const url = URL.createObjectURL(await res.blob());
      const save = document.createElement('a');
      save.href = url;
      save.download = a.textContent || '';
      document.body.append(save);
      save.click();
      save.remove();
      setTimeout(() => URL.revokeObjectURL(url), 60000);
    });
    return a;
  }

  return { fetch: authFetch, link, token };
})();
