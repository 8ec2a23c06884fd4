// Access to a service started with a token (hopper serve --token T, or HOPPER_TOKEN): every
// /api/ request then needs "Authorization: Bearer T". The dashboard asks for the token the first
// time the service answers 401, keeps it in this browser tab's sessionStorage (gone when the tab
// closes), and sends it with every request. Without a token set, requests go as they are.
//
//   Auth.fetch(url, options)  fetch with the header; on 401 asks once for the token and retries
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

  function ask() {
    if (!asking) {
      asking = new Promise((resolve) => {
        // A macrotask later, so that requests refused together share the question.
        setTimeout(() => {
          const t = window.prompt('This hopper service needs its access token ' +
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

  async function authFetch(url, options = {}) {
    const sent = token();
    const res = await fetch(url, withHeader(options, sent));
    if (res.status !== 401) return res;
    // A token asked for already (by another request) since this one was sent: use it.
    let t = token();
    if (t === sent) {
      try { sessionStorage.removeItem(KEY); } catch (e) { /* private mode */ }
      t = await ask();
    }
    if (!t) return res;
    return fetch(url, withHeader(options, t));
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
